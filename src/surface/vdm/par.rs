//! rayon where the `parallel` feature is on; without it the same calls run
//! one after another on std iterators. The results are identical: every
//! parallel loop of the table build writes disjoint rows, or maps fixed
//! chunks and collects them in order (no reduction depends on a split).

#[cfg(feature = "parallel")]
pub(crate) use rayon::prelude::*;

/// The threads a build runs on.
#[cfg(feature = "parallel")]
pub(crate) fn threads() -> usize {
    rayon::current_num_threads()
}

/// The threads a build runs on.
#[cfg(not(feature = "parallel"))]
pub(crate) fn threads() -> usize {
    1
}

#[cfg(not(feature = "parallel"))]
pub(crate) use sequential::*;

#[cfg(not(feature = "parallel"))]
mod sequential {
    /// rayon's slice methods, sequential.
    pub(crate) trait ParSlice<T> {
        fn par_chunks_mut(&mut self, size: usize) -> std::slice::ChunksMut<'_, T>;
        fn par_iter(&self) -> std::slice::Iter<'_, T>;
    }

    impl<T> ParSlice<T> for [T] {
        fn par_chunks_mut(&mut self, size: usize) -> std::slice::ChunksMut<'_, T> {
            self.chunks_mut(size)
        }
        fn par_iter(&self) -> std::slice::Iter<'_, T> {
            self.iter()
        }
    }

    /// rayon's `into_par_iter`, sequential.
    pub(crate) trait IntoParIter: IntoIterator + Sized {
        fn into_par_iter(self) -> Self::IntoIter {
            self.into_iter()
        }
    }

    impl<I: IntoIterator> IntoParIter for I {}
}
