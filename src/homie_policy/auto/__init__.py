"""π_auto: a small transformer policy trained on recorded demonstrations, and the driver
that lets it take the robot over (as a SOURCE_AUTO lease holder an operator can always
take back from)."""
