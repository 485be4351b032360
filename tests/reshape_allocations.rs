//! "Allocation-free after the first frame": bodies reshaped every frame, on both render paths and
//! at every level of detail, make no allocation larger than Bevy's own frame makes once each has
//! been shaped once (the per-thread scratch, the lent mesh buffers and the morph weights are
//! reused; a full body's or a level's buffer would be larger). One test in this binary, because
//! the allocation recorder is process-wide.
#![expect(
    unsafe_code,
    reason = "a global allocator that records the largest request"
)]

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use bevy::prelude::*;
use bevy_pca_body::plugin::{BodyLod, BodyModelPlugin, BodyRender, BodyShape, BodySkeleton};
use common::{ASSETS, headless_app, load_model, settle};

struct LargestAllocation;

static RECORDING: AtomicBool = AtomicBool::new(false);
static LARGEST: AtomicUsize = AtomicUsize::new(0);

impl LargestAllocation {
    fn record(size: usize) {
        if RECORDING.load(Ordering::Relaxed) {
            LARGEST.fetch_max(size, Ordering::Relaxed);
        }
    }
}

// SAFETY: forwards every call to the system allocator unchanged; only records sizes.
unsafe impl GlobalAlloc for LargestAllocation {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        Self::record(layout.size());
        // SAFETY: the caller's contract for `alloc`, passed on unchanged.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System` through this allocator with this `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        Self::record(new_size);
        // SAFETY: the caller's contract for `realloc`, passed on unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: LargestAllocation = LargestAllocation;

#[test]
fn reshaping_every_frame_allocates_no_body_sized_buffer_after_the_first() {
    let mut app = headless_app(ASSETS, BodyModelPlugin::default());
    let model = load_model(&mut app, "bodies/makehuman.pcabody");
    let mut bodies = Vec::new();
    for render in [BodyRender::OwnMesh, BodyRender::SharedMesh] {
        for k in 0..3 {
            let mut entity = app.world_mut().spawn((
                BodyShape::new(model.clone(), vec![0.5 * k as f32, -1.0]),
                render,
            ));
            // full detail alone (shaped in pairs), every level, and a skeleton
            if k > 0 {
                entity.insert(BodyLod::default());
            }
            if k == 2 {
                entity.insert(BodySkeleton);
            }
            bodies.push(entity.id());
        }
    }
    settle(&mut app);
    let reshape_all = |app: &mut App, frame: usize| {
        for (i, &body) in bodies.iter().enumerate() {
            let mut shape = app.world_mut().get_mut::<BodyShape>(body).unwrap();
            shape.coefficients = vec![(frame as f32 * 0.37 + i as f32).sin() * 2.0, 1.0, -0.5];
        }
        app.update();
    };
    for frame in 0..4 {
        reshape_all(&mut app, frame);
    }
    // Bevy's own frame, with nothing to reshape: its largest allocation (8 KiB here, a task
    // scope's) is the floor
    LARGEST.store(0, Ordering::Relaxed);
    RECORDING.store(true, Ordering::Relaxed);
    for _ in 0..8 {
        app.update();
    }
    let idle = LARGEST.swap(0, Ordering::Relaxed);
    for frame in 4..12 {
        reshape_all(&mut app, frame);
    }
    RECORDING.store(false, Ordering::Relaxed);
    let largest = LARGEST.load(Ordering::Relaxed);
    // a body's buffers are 13380 × 12 bytes (positions) at full detail, 3798 × 12 and 1318 × 12
    // at levels 1 and 2: any of them made again would be over Bevy's own largest
    assert!(
        idle <= 16 * 1024,
        "Bevy's idle frame allocates {idle} bytes at once"
    );
    assert!(
        largest <= idle,
        "a {largest}-byte allocation while reshaping six bodies a frame (Bevy's own frame: {idle})"
    );
}
