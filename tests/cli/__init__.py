"""Tests of markerservo.cli."""
