"""What comes after a run: one grasp checked, certificates verified, quality, exports."""
