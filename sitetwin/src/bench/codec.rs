//! `sitetwin bench codec --input F [--codec C] [--resolution-m R] [--intensity-bits 0|8] [--repeat N] [--json]`.

use sitetwin_core::PointCloud;
use sitetwin_proto::codec::{self, CodecId, CodecSpec};
use std::path::PathBuf;
use std::time::Instant;

/// The codecs the benchmark can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchCodec {
    /// The default codec (`CODEC_ID_QUANT_PREDICT_HUFFMAN`).
    QuantPredictHuffman,
    /// The foundation codec, Cloudini's algorithm (`CODEC_ID_QUANT_DELTA_ZSTD`).
    QuantDeltaZstd,
}

impl BenchCodec {
    fn id(self) -> CodecId {
        match self {
            Self::QuantPredictHuffman => CodecId::QuantPredictHuffman,
            Self::QuantDeltaZstd => CodecId::QuantDeltaZstd,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::QuantPredictHuffman => "quant_predict_huffman",
            Self::QuantDeltaZstd => "quant_delta_zstd",
        }
    }
}

/// Arguments of the codec benchmark.
#[derive(Debug, clap::Args)]
pub struct CodecArgs {
    /// Point-cloud file: .pcd, .ply, .las or .laz.
    #[arg(long)]
    pub input: PathBuf,
    /// Codec to run.
    #[arg(long, value_enum, default_value_t = BenchCodec::QuantPredictHuffman)]
    pub codec: BenchCodec,
    /// Quantisation step, m.
    #[arg(long, default_value_t = 0.01)]
    pub resolution_m: f64,
    /// Intensity bits per point: 0 or 8.
    #[arg(long, default_value_t = 8)]
    pub intensity_bits: u8,
    /// Timed repetitions; the median is reported.
    #[arg(long, default_value_t = 11)]
    pub repeat: usize,
    /// Print one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

fn max_error_m(original: &PointCloud, decoded: &PointCloud) -> f64 {
    original
        .xyz
        .iter()
        .zip(&decoded.xyz)
        .filter(|(a, _)| a.iter().all(|c| c.is_finite()))
        .flat_map(|(a, b)| (0..3).map(move |k| (f64::from(a[k]) - f64::from(b[k])).abs()))
        .fold(0.0, f64::max)
}

/// Runs the benchmark on one core.
pub fn run(args: &CodecArgs) -> anyhow::Result<()> {
    // The error names the file.
    let loaded = sitetwin_formats::read_cloud(&args.input)?;
    let cloud = loaded.cloud;
    let spec = CodecSpec {
        id: args.codec.id(),
        resolution_m: args.resolution_m,
        intensity_bits: args.intensity_bits,
    };
    let repeat = args.repeat.max(1);
    let mut encode_s = Vec::with_capacity(repeat);
    let mut payload = Vec::new();
    for _ in 0..repeat {
        let t = Instant::now();
        payload = codec::encode(&cloud, &spec)?;
        encode_s.push(t.elapsed().as_secs_f64());
    }
    let mut decode_s = Vec::with_capacity(repeat);
    let mut decoded = PointCloud::default();
    for _ in 0..repeat {
        let t = Instant::now();
        decoded = codec::decode(&payload, &spec, cloud.len())?;
        decode_s.push(t.elapsed().as_secs_f64());
    }
    let points = cloud.len();
    let mpts = |s: f64| points as f64 / s / 1e6;
    let result = serde_json::json!({
        "input": args.input.display().to_string(),
        "codec": args.codec.name(),
        "resolution_m": args.resolution_m,
        "intensity_bits": args.intensity_bits,
        "points": points,
        "bytes": payload.len(),
        "bytes_per_point": payload.len() as f64 / points.max(1) as f64,
        "max_error_m": max_error_m(&cloud, &decoded),
        "encode_mpts_s": mpts(median(encode_s)),
        "decode_mpts_s": mpts(median(decode_s)),
    });
    if args.json {
        println!("{result}");
    } else {
        println!("codec                  resolution_m  intensity_bits  points    bytes/pt  max_error_m  encode Mpt/s  decode Mpt/s");
        println!(
            "{:<21}  {:<12}  {:<14}  {:<8}  {:<8.3}  {:<11.5}  {:<12.1}  {:.1}",
            args.codec.name(),
            args.resolution_m,
            args.intensity_bits,
            points,
            result["bytes_per_point"].as_f64().unwrap_or(f64::NAN),
            result["max_error_m"].as_f64().unwrap_or(f64::NAN),
            result["encode_mpts_s"].as_f64().unwrap_or(f64::NAN),
            result["decode_mpts_s"].as_f64().unwrap_or(f64::NAN),
        );
    }
    Ok(())
}
