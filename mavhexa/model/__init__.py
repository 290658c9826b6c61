"""Plant model: rigid body, rotors and environment."""
