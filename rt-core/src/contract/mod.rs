//! The contract between the processes and their users: parameters (and later payloads, channels, scenarios).
