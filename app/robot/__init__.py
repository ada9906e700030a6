"""Robot drivers (simulation, Segway RMP), the world map and time-to-goal estimates."""
