"""Hardware drivers (Dynamixel gantry, photometers, power meter). Filled in by later issues."""
