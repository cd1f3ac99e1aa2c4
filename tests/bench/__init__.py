"""Tests of markerservo.bench."""
