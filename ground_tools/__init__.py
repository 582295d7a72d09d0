"""ground_tools."""
