"""Tests of markerservo.behaviors."""
