//! What recording compute work costs the CPU through wgpu: N dispatches of a trivial kernel
//! recorded one compute pass each (as every stage was before `PassTimer::compute_pass` shared
//! one) or all in one pass, timed on the CPU (recording, submission) and to completion. A diagnostic for the
//! frame loop's CPU time (`render --input` spends its steps' time recording, not waiting).
//!
//!     cargo run --release -p metasurf-gpu --example record_cost -- [N] [REPEATS] [THREADS]
use metasurf_gpu::GpuContext;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let n: u32 = args.get(1).map_or(Ok(200), |s| s.parse())?;
    let repeats: usize = args.get(2).map_or(Ok(30), |s| s.parse())?;
    let threads: u32 = args.get(3).map_or(Ok(16384), |s| s.parse())?;
    let ctx = GpuContext::new()?;
    let (device, queue) = (&ctx.device, &ctx.queue);
    println!("{}: {n} dispatches of {threads} threads, {repeats} repeats", ctx.describe());
    // A kernel over `k` storage buffers (the PBF passes bind 20): a[i] += the others' [i].
    let make = |k: usize| {
        let mut src = String::new();
        for j in 0..k {
            src += &format!("@group(0) @binding({j}) var<storage, read_write> b{j}: array<f32>;\n");
        }
        src +=
            "@compute @workgroup_size(256) fn main(@builtin(global_invocation_id) id: vec3u) {\n";
        src += "if (id.x < arrayLength(&b0)) { var s = 0.0;";
        for j in 1..k {
            src += &format!(" s += b{j}[id.x];");
        }
        src += " b0[id.x] = b0[id.x] + s; } }";
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("record_cost"),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("record_cost"),
            layout: None,
            module: &module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        let bufs: Vec<wgpu::Buffer> = (0..k)
            .map(|_| {
                device.create_buffer(&wgpu::BufferDescriptor {
                    label: None,
                    size: u64::from(threads) * 4,
                    usage: wgpu::BufferUsages::STORAGE,
                    mapped_at_creation: false,
                })
            })
            .collect();
        let entries: Vec<wgpu::BindGroupEntry> = bufs
            .iter()
            .enumerate()
            .map(|(j, b)| wgpu::BindGroupEntry {
                binding: j as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        (pipeline, bind, bufs)
    };
    let groups = threads.div_ceil(256);
    for (label, one_pass, k) in [
        ("2 buffers, one pass per dispatch", false, 2),
        ("2 buffers, one pass for all", true, 2),
        ("16 buffers, one pass per dispatch", false, 16),
        ("16 buffers, one pass for all", true, 16),
    ] {
        let (pipeline, bind, _bufs) = make(k);
        let (mut rec, mut sub, mut all) = (Vec::new(), Vec::new(), Vec::new());
        for r in 0..repeats + 3 {
            let t0 = Instant::now();
            let mut enc = device.create_command_encoder(&Default::default());
            if one_pass {
                let mut pass = enc.begin_compute_pass(&Default::default());
                for _ in 0..n {
                    pass.set_pipeline(&pipeline);
                    pass.set_bind_group(0, &bind, &[]);
                    pass.dispatch_workgroups(groups, 1, 1);
                }
            } else {
                for _ in 0..n {
                    let mut pass = enc.begin_compute_pass(&Default::default());
                    pass.set_pipeline(&pipeline);
                    pass.set_bind_group(0, &bind, &[]);
                    pass.dispatch_workgroups(groups, 1, 1);
                }
            }
            let cmd = enc.finish();
            let t1 = Instant::now();
            queue.submit([cmd]);
            let t2 = Instant::now();
            device.poll(wgpu::PollType::wait_indefinitely())?;
            let t3 = Instant::now();
            if r >= 3 {
                rec.push((t1 - t0).as_secs_f64() * 1e6 / f64::from(n));
                sub.push((t2 - t1).as_secs_f64() * 1e6);
                all.push((t3 - t0).as_secs_f64() * 1e6 / f64::from(n));
            }
        }
        let med = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        println!(
            "{label}: recording {:.2} us per dispatch, submit {:.1} us, to completion {:.2} us per dispatch (medians)",
            med(&mut rec),
            med(&mut sub),
            med(&mut all)
        );
    }
    Ok(())
}
