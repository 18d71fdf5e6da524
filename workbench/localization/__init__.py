"""Localization on RNR-Map++: the correlation localizer (section III-B), the particle filter, session replay."""
