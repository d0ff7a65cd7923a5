"""Experiments on the system: scenarios and their files, truth labels, runs, datasets, the emulator, the monolithic reference."""
