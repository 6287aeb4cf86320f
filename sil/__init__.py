"""Software-in-the-loop: the GHV plant, the bus, the flight computer and the scenarios."""
