"""The world: grid, objects, perception, the ground truth and the vehicle's world model."""
