"""What a person looks at: offscreen renders, plots of a run and of a suite, colours."""
