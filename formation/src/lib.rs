//! Neighbour-referenced platoon of differential-drive robots.
