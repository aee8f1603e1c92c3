//! Reading a bag with [`BagReader`] (the damage-tolerant linear pass every replay uses) against
//! the `mcap` crate's own `MessageReader` on the same file, three rounds, medians printed.
//!
//! ```sh
//! cargo run --release -p sitetwin -- sim record --scenario grading --seed 11 --duration-s 60 --out /tmp/simrec
//! cargo run --release -p sitetwin-formats --example bag_read_bench -- /tmp/simrec/grading.mcap
//! ```

use sitetwin_formats::ros2::BagReader;
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path: PathBuf = std::env::args()
        .nth(1)
        .ok_or("usage: bag_read_bench <bag.mcap>")?
        .into();
    let (mut peer, mut ours) = (Vec::new(), Vec::new());
    let (mut peer_bytes, mut our_bytes) = (0u64, 0u64);
    for _ in 0..3 {
        let t = Instant::now();
        let file = std::io::BufReader::new(std::fs::File::open(&path)?);
        peer_bytes = 0;
        for m in mcap::io::MessageReader::new(file) {
            peer_bytes += m?.data.len() as u64;
        }
        peer.push(t.elapsed().as_secs_f64());

        let t = Instant::now();
        our_bytes = 0;
        BagReader::open(&path)?.for_each(
            |_| true,
            |m| {
                our_bytes += m.data.len() as u64;
                ControlFlow::Continue(())
            },
        )?;
        ours.push(t.elapsed().as_secs_f64());
    }
    assert_eq!(peer_bytes, our_bytes, "both readers read every message");
    let (peer, ours) = (median(peer), median(ours));
    println!(
        "{} MB of messages: mcap MessageReader {:.3} s ({:.0} MB/s), BagReader {:.3} s ({:.0} MB/s), ratio {:.2}",
        our_bytes / 1_000_000,
        peer,
        our_bytes as f64 / peer / 1e6,
        ours,
        our_bytes as f64 / ours / 1e6,
        ours / peer
    );
    Ok(())
}
