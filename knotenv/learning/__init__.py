"""Learning from demonstrations: DART-noised scripted demos (:mod:`.dart`) and behaviour cloning into an
SB3 policy (:mod:`.bc`)."""
