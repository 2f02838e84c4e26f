"""Point-goal controllers: drive to a sub-goal with discrete actions."""
