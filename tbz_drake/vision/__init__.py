"""Camera model and homographies, pure numpy."""
