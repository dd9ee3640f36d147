//! Reading a VMRD-layout data set (what `duqim-sim dataset` writes).

use std::path::{Path, PathBuf};

use crate::error::{PerceptionError, Result};
use crate::metrics::TruthImage;

/// One annotated image of a split.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// Image id (file stem).
    pub id: String,
    /// Scene family (the id's prefix, e.g. `orderly`).
    pub family: String,
    /// The RGB image file.
    pub image: PathBuf,
    /// The annotation file.
    pub annotation: PathBuf,
}

fn data_err(path: &Path, detail: impl Into<String>) -> PerceptionError {
    PerceptionError::Data {
        path: path.to_path_buf(),
        detail: detail.into(),
    }
}

/// The entries of `ImageSets/Main/<split>.txt` under `root`.
pub fn split(root: &Path, split: &str) -> Result<Vec<Entry>> {
    let list = root.join("ImageSets/Main").join(format!("{split}.txt"));
    let text = std::fs::read_to_string(&list).map_err(|e| {
        data_err(
            &list,
            format!(
                "{e}; is {} a data set written by `duqim-sim dataset`?",
                root.display()
            ),
        )
    })?;
    text.split_whitespace()
        .map(|id| {
            let image = root.join("JPEGImages").join(format!("{id}.png"));
            if !image.is_file() {
                return Err(data_err(&image, "missing (only PNG images are read)"));
            }
            Ok(Entry {
                id: id.to_owned(),
                family: id.split('_').next().unwrap_or("all").to_owned(),
                image,
                annotation: root.join("Annotations").join(format!("{id}.xml")),
            })
        })
        .collect()
}

/// An RGB8 image: (width, height, bytes).
pub fn read_rgb(path: &Path) -> Result<(usize, usize, Vec<u8>)> {
    let file = std::fs::File::open(path).map_err(|e| data_err(path, e.to_string()))?;
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder
        .read_info()
        .map_err(|e| data_err(path, e.to_string()))?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| data_err(path, "image too large"))?;
    let mut buf = vec![0; size];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| data_err(path, e.to_string()))?;
    buf.truncate(info.buffer_size());
    let (w, h) = (info.width as usize, info.height as usize);
    let rgb = match info.color_type {
        png::ColorType::Rgb => buf,
        png::ColorType::Rgba => buf
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect(),
        png::ColorType::Grayscale => buf.iter().flat_map(|&g| [g, g, g]).collect(),
        other => {
            return Err(data_err(
                path,
                format!("unsupported PNG colour type {other:?}"),
            ));
        }
    };
    Ok((w, h, rgb))
}

fn child_text<'a>(node: roxmltree::Node<'a, 'a>, name: &str) -> Option<&'a str> {
    node.children()
        .find(|c| c.has_tag_name(name))
        .and_then(|c| c.text())
        .map(str::trim)
}

/// Boxes and relations of one annotation (binary classes: every object is 0).
pub fn read_truth(path: &Path) -> Result<TruthImage> {
    let text = std::fs::read_to_string(path).map_err(|e| data_err(path, e.to_string()))?;
    let doc = roxmltree::Document::parse(&text).map_err(|e| data_err(path, e.to_string()))?;
    let mut boxes = Vec::new();
    let mut index = Vec::new();
    let mut fathers = Vec::new();
    for obj in doc.descendants().filter(|n| n.has_tag_name("object")) {
        let bb = obj
            .children()
            .find(|c| c.has_tag_name("bndbox"))
            .ok_or_else(|| data_err(path, "object without <bndbox>"))?;
        let coord = |name: &str| -> Result<f32> {
            child_text(bb, name)
                .and_then(|t| t.parse::<f32>().ok())
                .filter(|v| v.is_finite())
                .ok_or_else(|| data_err(path, format!("bad or missing <{name}>")))
        };
        // VOC: 1-based inclusive → 0-based with an exclusive max.
        let b = [
            coord("xmin")? - 1.0,
            coord("ymin")? - 1.0,
            coord("xmax")?,
            coord("ymax")?,
        ];
        if b[2] <= b[0] || b[3] <= b[1] {
            return Err(data_err(path, format!("empty box {b:?}")));
        }
        boxes.push(b);
        let i: usize = child_text(obj, "index")
            .and_then(|t| t.parse().ok())
            .unwrap_or(index.len());
        index.push(i);
        let f: Vec<usize> = obj
            .children()
            .find(|c| c.has_tag_name("father"))
            .map(|f| {
                f.children()
                    .filter(|c| c.has_tag_name("num"))
                    .filter_map(|c| c.text()?.trim().parse().ok())
                    .collect()
            })
            .unwrap_or_default();
        fathers.push(f);
    }
    let n = boxes.len();
    let mut rel = vec![vec![false; n]; n];
    for (i, fs) in fathers.iter().enumerate() {
        for f in fs {
            if let Some(j) = index.iter().position(|x| x == f) {
                rel[i][j] = true;
            }
        }
    }
    Ok(TruthImage {
        boxes,
        classes: vec![0; n],
        rel,
    })
}
