"""Environments: the symbolic body, the batched body, and (with robosuite) the physics body."""
