"""Missions on a map: routes for the three path classes, scenario types, generators and banks."""
