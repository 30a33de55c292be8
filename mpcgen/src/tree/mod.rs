//! Binary search tree over the partition (see issue 3).
