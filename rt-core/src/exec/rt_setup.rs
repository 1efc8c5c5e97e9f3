//! Real-time setup of a process, each step verified by reading the state back from the OS.
