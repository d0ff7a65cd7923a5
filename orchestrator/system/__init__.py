"""The system and its exchange formats: the system spec, SSP read/write, units, vendor replacement, the container FMU."""
