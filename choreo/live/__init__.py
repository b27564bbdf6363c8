"""choreo live: a dancer that dances to the music as it plays."""
