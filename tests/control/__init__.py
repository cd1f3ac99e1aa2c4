"""Tests of markerservo.control."""
