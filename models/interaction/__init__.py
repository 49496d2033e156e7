"""Physical interaction: the frames between a person's hand, the admittance and the hand task."""
