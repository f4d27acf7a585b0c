"""Adapters between hnbf and other simulators; each imports its simulator only when called."""
