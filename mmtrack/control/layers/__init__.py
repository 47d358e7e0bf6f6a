"""What an MPC controller composes around its solver, each owning its state: the disturbance
observer, the payload estimate, the joint-speed governor, the controlled stop, and the
actuator-delay compensation (a wrapper around any controller)."""
