//! `metasurf info`: the GPU adapters wgpu finds, their features and limits, and the one
//! metasurf chooses.
//!
//! How it works: `metasurf_gpu::context::list_adapters` gives the adapters in order of preference
//! (discrete GPU first) and the index of the chosen one (the first, or the one whose name
//! `METASURF_ADAPTER` contains); this prints them as text or as one JSON object, and fails when
//! there is no adapter at all (text only).

use anyhow::{bail, Result};
use clap::Args;

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

pub fn run(args: InfoArgs) -> Result<()> {
    let (adapters, chosen) = metasurf_gpu::device::context::list_adapters();
    if args.json {
        let v = serde_json::json!({ "adapters": adapters, "chosen": chosen });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    if adapters.is_empty() {
        bail!("no GPU adapter found (without a GPU, install Mesa's lavapipe: apt-get install -y mesa-vulkan-drivers)");
    }
    for (k, a) in adapters.iter().enumerate() {
        let mark = if Some(k) == chosen { "  <- chosen" } else { "" };
        println!("[{k}] {} ({}, {}){mark}", a.name, a.backend, a.device_type);
        println!("    driver: {} {}", a.driver, a.driver_info);
        println!(
            "    timestamp queries: {}, Rgba32Float blending: {}, max storage binding {} MiB, max buffer {} MiB",
            a.timestamp_query,
            a.float32_blendable,
            a.max_storage_buffer_binding_size >> 20,
            a.max_buffer_size >> 20
        );
        println!("    features: {}", a.features.join(", "));
    }
    if chosen.is_none() {
        println!("METASURF_ADAPTER matches no adapter");
    }
    Ok(())
}
