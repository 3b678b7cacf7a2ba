"""Assist control: the controller's playback, phase estimation and re-plan logic, a simulated wearer."""
