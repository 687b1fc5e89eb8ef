"""Enrolment: photos of a person and their height -> an identity profile."""
