"""The companion daemon: configuration, mission planning, the run loop and its commands."""
