//! A parallel map over a slice on scoped threads (one chunk per available core), for the build
//! steps that treat each training body alone.

/// `f(i, &items[i])` for every item, in order, on up to `available_parallelism` threads.
///
/// # Panics
/// If `f` panics on a thread.
pub fn parallel_map<T: Sync, R: Send>(items: &[T], f: impl Fn(usize, &T) -> R + Sync) -> Vec<R> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(items.len())
        .max(1);
    if threads == 1 {
        return items.iter().enumerate().map(|(i, t)| f(i, t)).collect();
    }
    let size = items.len().div_ceil(threads);
    let f = &f;
    std::thread::scope(|scope| {
        let workers: Vec<_> = items
            .chunks(size)
            .enumerate()
            .map(|(c, chunk)| {
                scope.spawn(move || {
                    chunk
                        .iter()
                        .enumerate()
                        .map(|(i, t)| f(c * size + i, t))
                        .collect::<Vec<R>>()
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().expect("a worker thread panicked"))
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_item_once_in_order_with_its_index() {
        for len in [0, 1, 2, 3, 7, 100] {
            let items: Vec<u64> = (0..len).map(|i| i * 3).collect();
            let out = parallel_map(&items, |i, &x| (i, x + 1));
            let expected: Vec<(usize, u64)> = (0..len).map(|i| (i as usize, i * 3 + 1)).collect();
            assert_eq!(out, expected, "{len} items");
        }
    }
}
