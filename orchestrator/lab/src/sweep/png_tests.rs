//! Under the `png` feature: a sweep summary writes a 300 dpi PNG beside every SVG figure.
use std::collections::BTreeSet;
use std::path::Path;
use std::sync::Arc;

use swarm_agent::PolicyRegistry;

use super::figure::png_px;
use super::*;

/// The width and height in a PNG's IHDR chunk, after checking the 8-byte signature.
fn ihdr_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    // The first chunk: 4-byte length, "IHDR", then width and height (big-endian u32).
    assert_eq!(&bytes[12..16], b"IHDR", "first chunk");
    let be =
        |at: usize| u32::from_be_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
    (be(16), be(20))
}

/// How many distinct colours the decoded image has (stops counting at `cap`).
fn distinct_colours(path: &Path, cap: usize) -> usize {
    let file = std::fs::File::open(path).expect("open png");
    let mut reader = png::Decoder::new(file).read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("png frame");
    let px = info.color_type.samples() * usize::from(info.bit_depth as u8).div_ceil(8);
    let mut seen: BTreeSet<&[u8]> = BTreeSet::new();
    for p in buf[..info.buffer_size()].chunks_exact(px) {
        seen.insert(p);
        if seen.len() >= cap {
            break;
        }
    }
    seen.len()
}

#[test]
fn a_sweep_summary_writes_a_300_dpi_png_per_svg() {
    let dir = tempfile::tempdir().expect("tempdir");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let sweep_file = dir.path().join("tiny.toml");
    let scenario = root.join("scenarios/counterexample.toml");
    std::fs::write(
        &sweep_file,
        format!(
            "name = \"tiny\"\npolicies = [\"straight\", \"orca-alpha\"]\nseeds = [1]\nmax_ticks = 20\n\
             [[families]]\nname = \"ce\"\nscenario = {:?}\nparam = \"counterexample.jitter_m\"\nvalues = [0.1, 0.2]\n",
            scenario.display().to_string()
        ),
    )
    .expect("write");
    let out = dir.path().join("out");
    let args = SweepArgs {
        file: sweep_file,
        out: Some(out.clone()),
        processes: false,
        jobs: Some(2),
        quiet: true,
        shard: None,
        allow_lost_agents: false,
    };
    let done = sweep(&args, &Arc::new(PolicyRegistry::builtin())).expect("sweep");
    assert_eq!((done.cases, done.failed), (4, 0));
    let svgs: Vec<_> = std::fs::read_dir(&out)
        .expect("read out")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "svg"))
        .collect();
    // Every metric with data has a figure (success, losses, separation, compute at least).
    assert!(svgs.len() >= 4, "figures: {svgs:?}");
    // 760 × 440 CSS px (96 dpi) at 300 dpi.
    assert_eq!(png_px(), (2375, 1375));
    for svg in &svgs {
        let png = svg.with_extension("png");
        let bytes = std::fs::read(&png).unwrap_or_else(|e| panic!("{}: {e}", png.display()));
        assert_eq!(ihdr_size(&bytes), png_px(), "{}", png.display());
        // White page, black axes and text, coloured lines: far more than one colour.
        let colours = distinct_colours(&png, 16);
        assert!(colours > 1, "{} has {colours} colour(s)", png.display());
    }
}
