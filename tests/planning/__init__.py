"""Tests of markerservo.planning."""
