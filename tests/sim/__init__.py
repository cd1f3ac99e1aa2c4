"""Tests of markerservo.sim."""
