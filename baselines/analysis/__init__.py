"""Pure analysis behind the eval reports: tracking metrics, the Fig. 5 gait analysis, fall statistics."""
