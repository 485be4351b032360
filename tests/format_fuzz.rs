//! Thousands of random and mutated byte strings through the `.pcabody` loader: it never panics
//! and never makes an allocation much larger than its input. One test in this binary, because
//! the allocation counter is process-wide.
#![expect(
    unsafe_code,
    reason = "a global allocator that records the largest request"
)]

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use bevy_pca_body::core::NormalRng;
use bevy_pca_body::geometry::Landmarks;
use bevy_pca_body::io::{from_bytes, to_bytes};
use bevy_pca_body::model::{
    BuildOptions, ComponentSelection, FeatureRegression, Semantics, build_model,
};

struct LargestAllocation;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards every call to the system allocator unchanged; only records sizes.
unsafe impl GlobalAlloc for LargestAllocation {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: the caller's contract for `alloc`, passed on unchanged.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System` through this allocator with this `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        // SAFETY: the caller's contract for `realloc`, passed on unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: LargestAllocation = LargestAllocation;

#[test]
fn random_and_mutated_inputs_never_panic_or_allocate_hugely() {
    let options = BuildOptions::default()
        .components(ComponentSelection::Count(4))
        .samples(Some(50));
    let model = build_model(&common::set(8, 3), &options, &mut |_| {}).unwrap();
    // a SEMA chunk too, so its decoding is fuzzed (sphere bodies have no landmarks to find)
    let features: Vec<Vec<f64>> = (0..8).map(|i| vec![i as f64, (i * i) as f64]).collect();
    let coefficients: Vec<Vec<f64>> = (0..8)
        .map(|i| (0..4).map(|j| ((i + j) % 3) as f64 - 1.0).collect())
        .collect();
    let regression =
        FeatureRegression::fit(vec!["a".into(), "b".into()], &features, &coefficients).unwrap();
    let semantics = Semantics {
        landmarks: Landmarks {
            crotch: 0,
            hips: 1,
            waist: 2,
            chest: 3,
        },
        density: 985.0,
        regression,
    };
    let model = model.with_semantics(Some(semantics)).unwrap();
    let valid = to_bytes(&model);
    assert_eq!(from_bytes(&valid).unwrap(), model);
    let mut rng = NormalRng::new(99);
    let rejected = fuzz(&valid, 6000, &mut rng);
    assert!(
        rejected > 5000,
        "almost every damaged input is rejected ({rejected})"
    );
    // The shipped model (mesh, PCA, upsampling map, semantics and the RIG chunk) damaged the
    // same ways, in this test (the allocation counter is global: no other test may run beside it).
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let valid = std::fs::read(path).unwrap();
    assert!(from_bytes(&valid).unwrap().rig().is_some());
    let mut rng = NormalRng::new(7);
    let rejected = fuzz(&valid, 300, &mut rng);
    // its checksums refuse every damaged copy but those the damage left as they were (a slice
    // of nothing removed or duplicated)
    assert!(rejected > 290, "{rejected} of 300 damaged inputs rejected");
    // the same file without its checksums (as files from before them are read): the chunk
    // decoders and the model's validation behind them, fuzzed; a flip inside the float data may
    // still read as a model, and every model read gives finite bodies and joints
    let unchecked = without_sums(&valid);
    assert!(from_bytes(&unchecked).is_ok());
    let rejected = fuzz(&unchecked, 300, &mut rng);
    assert!(rejected > 150, "{rejected} of 300 damaged inputs rejected");
}

/// `bytes` (a `.pcabody` file) with its `SUMS` chunk, the last, taken out.
fn without_sums(bytes: &[u8]) -> Vec<u8> {
    let count = u32::from_le_bytes(bytes[12..16].try_into().unwrap());
    let mut at = 16;
    for _ in 0..count - 1 {
        let len = u64::from_le_bytes(bytes[at + 4..at + 12].try_into().unwrap()) as usize;
        at += 12 + len;
    }
    assert_eq!(&bytes[at..at + 4], b"SUMS");
    let mut out = bytes[..at].to_vec();
    out[12..16].copy_from_slice(&(count - 1).to_le_bytes());
    out
}

/// Reads `rounds` inputs made from `valid` (noise, flipped bits, truncations, huge length
/// fields, slices removed and duplicated, in turn), checking the largest allocation of each
/// read; the number rejected.
fn fuzz(valid: &[u8], rounds: usize, rng: &mut NormalRng) -> usize {
    let mut below = |n: usize| (rng.next_u64() % n.max(1) as u64) as usize;
    let mut rejected = 0;
    for round in 0..rounds {
        let input: Vec<u8> = match round % 6 {
            // pure noise, with and without the magic
            0 => (0..below(300)).map(|_| below(256) as u8).collect(),
            1 => {
                let mut v = b"PCABODY\0\x01\0\0\0".to_vec();
                v.extend((0..below(200)).map(|_| below(256) as u8));
                v
            }
            // flipped bytes
            2 => {
                let mut v = valid.to_vec();
                for _ in 0..1 + below(8) {
                    let at = below(v.len());
                    v[at] ^= 1 << below(8);
                }
                v
            }
            // truncated
            3 => valid[..below(valid.len())].to_vec(),
            // a huge value written over a random 8-byte window (length fields, varints)
            4 => {
                let mut v = valid.to_vec();
                let at = below(v.len() - 8);
                v[at..at + 8].copy_from_slice(&[0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x7f]);
                v
            }
            // spliced: a random slice removed or duplicated
            _ => {
                let mut v = valid.to_vec();
                let (a, b) = (below(v.len()), below(v.len()));
                let (a, b) = (a.min(b), a.max(b));
                if (round / 6) % 2 == 0 {
                    v.drain(a..b);
                } else {
                    let copy = v[a..b].to_vec();
                    v.splice(a..a, copy);
                }
                v
            }
        };
        LARGEST.store(0, Ordering::Relaxed);
        let result = from_bytes(&input);
        let largest = LARGEST.load(Ordering::Relaxed);
        assert!(
            largest <= 8 * input.len() + (2 << 20),
            "round {round}: a {largest}-byte allocation for {} input bytes",
            input.len()
        );
        match result {
            Err(_) => rejected += 1,
            // whatever loads gives finite bodies (and joints) within the coefficients' reach
            Ok(model) => {
                for c in [0.0f32, 3.0, -1000.0] {
                    let coefficients = vec![c; model.component_count()];
                    let body = model.evaluate_to_vec(&coefficients).unwrap();
                    assert!(
                        body.iter().flatten().all(|v| v.is_finite()),
                        "round {round}"
                    );
                    if model.rig().is_some() {
                        let joints = model.joints(&coefficients).unwrap();
                        assert!(
                            joints.iter().flatten().all(|v| v.is_finite()),
                            "round {round}"
                        );
                    }
                }
            }
        }
    }
    rejected
}
