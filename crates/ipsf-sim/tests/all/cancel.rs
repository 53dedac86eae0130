//! An interrupt (a cancelled token, ipsf_core::cancel) stops a simulation
//! with `Error::Interrupted`; without one, the same scene simulates.

use std::path::Path;

use ipsf_core::Error;
use ipsf_core::cancel::CancelToken;
use ipsf_sim::{Overrides, load_scene, simulate};

#[test]
fn a_cancelled_token_interrupts_the_simulation() {
    let scene =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/moving_objects_sweep.toml");
    let overrides = Overrides {
        size_px: Some((64, 48)),
        ..Overrides::default()
    };
    let loaded = load_scene(&scene, &overrides).unwrap();
    let token = CancelToken::new();
    assert!(
        token
            .scope(|| simulate(&loaded.scene, &loaded.camera))
            .is_ok()
    );
    token.cancel();
    let r = token.scope(|| simulate(&loaded.scene, &loaded.camera));
    assert!(matches!(r, Err(Error::Interrupted)), "{:?}", r.err());
}
