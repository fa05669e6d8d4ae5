//! A float with a total order, for the heaps that search best first (the nearest-neighbour
//! query's cells, the wavefront's cells).

/// `f64` ordered by [`f64::total_cmp`], so it can key a `BinaryHeap`; the values put in are
/// never NaN.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Ordered(pub(crate) f64);

impl Eq for Ordered {}

impl PartialOrd for Ordered {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Ordered {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}
