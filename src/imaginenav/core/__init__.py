"""Contracts shared by every component: data types, frames, protocols and registries."""
