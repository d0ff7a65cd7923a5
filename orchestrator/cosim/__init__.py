"""The co-simulation engine: FMU loading and extraction, the master, the CS and ME slaves, process isolation."""
