"""Simulated rig: physics and wire-level device emulators. Filled in by later issues."""
