"""Tests of markerservo.ros."""
