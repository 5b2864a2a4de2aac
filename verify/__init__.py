"""verify: the registry of the paper's claims, the checks behind each verdict, and the
reproduction of the paper's experiments."""
