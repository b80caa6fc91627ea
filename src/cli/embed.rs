//! `omg embed`: sentence embeddings of the given texts, as omg's model sees them.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use omg::text::cache::{self, CachedEncoder};
use omg::text::encoder::{self, TextEncoder, DIM};

/// Output format of `omg embed`.
#[derive(Clone, Copy, Debug, ValueEnum)]
enum EmbedFormat {
    /// One line per text: the numbers separated by spaces.
    Text,
    /// `{"dim": 384, "embeddings": [[...], ...]}`.
    Json,
}

/// Arguments of `omg embed`.
#[derive(Debug, Args)]
pub struct EmbedArgs {
    /// The texts to embed.
    #[arg(required = true)]
    texts: Vec<String>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = EmbedFormat::Text)]
    format: EmbedFormat,
    /// Directory of the text model (default: $OMG_TEXT_MODEL, then where scripts/setup.sh put it).
    #[arg(long)]
    text_model: Option<PathBuf>,
    /// Do not read or write the embedding cache.
    #[arg(long)]
    no_cache: bool,
}

/// Runs `omg embed`.
pub fn run(args: EmbedArgs) -> anyhow::Result<()> {
    let dir = encoder::locate(args.text_model.as_deref())?;
    let model = TextEncoder::load(&dir)?;
    let cache_dir = if args.no_cache {
        None
    } else {
        cache::default_dir()
    };
    let mut cached = CachedEncoder::new(&model, cache_dir);
    let texts: Vec<&str> = args.texts.iter().map(String::as_str).collect();
    let embeddings = cached.embed(&texts)?;
    match args.format {
        EmbedFormat::Json => {
            let doc = serde_json::json!({ "dim": DIM, "embeddings": embeddings });
            println!("{doc}");
        }
        EmbedFormat::Text => {
            for e in &embeddings {
                let line: Vec<String> = e.iter().map(|v| v.to_string()).collect();
                println!("{}", line.join(" "));
            }
        }
    }
    Ok(())
}
