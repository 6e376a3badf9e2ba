"""trep-pin: redundant manipulators on compliant bases, with vibration suppression."""
