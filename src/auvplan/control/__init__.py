"""Guidance and control: how the vehicle gets where a primitive wants it."""
