//! Reading a VMRD-layout data set (what `duqim-sim dataset` writes).

use std::path::{Path, PathBuf};

use duqim_shared::msg::{CameraFrameHeader, FrameLayout, Intrinsics, Pose};
use glam::{DAffine3, DQuat, DVec3};
use serde_json::Value;

use super::metrics::TruthImage;
use crate::error::{PerceptionError, Result};

/// One annotated image of a split.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// Image id (file stem).
    pub id: String,
    /// Scene family (the id's prefix, e.g. `orderly`).
    pub family: String,
    /// The data set's folder (for the view's depth and sidecar).
    pub root: PathBuf,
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
                root: root.to_path_buf(),
                image,
                annotation: root.join("Annotations").join(format!("{id}.xml")),
            })
        })
        .collect()
}

/// A decoded PNG: its header and pixel bytes, after `transformations`.
fn decode_png(
    path: &Path,
    transformations: png::Transformations,
) -> Result<(png::OutputInfo, Vec<u8>)> {
    let file = std::fs::File::open(path).map_err(|e| data_err(path, e.to_string()))?;
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(transformations);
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
    Ok((info, buf))
}

/// An RGB8 image: (width, height, bytes).
pub fn read_rgb(path: &Path) -> Result<(usize, usize, Vec<u8>)> {
    let (info, buf) = decode_png(
        path,
        png::Transformations::EXPAND | png::Transformations::STRIP_16,
    )?;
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

/// A 16-bit grey depth image in millimetres (the data set's `Depth/`), in
/// metres; it must be `width`×`height`.
pub fn read_depth(path: &Path, width: usize, height: usize) -> Result<Vec<f32>> {
    let (info, buf) = decode_png(path, png::Transformations::IDENTITY)?;
    if info.color_type != png::ColorType::Grayscale
        || info.bit_depth != png::BitDepth::Sixteen
        || (info.width as usize, info.height as usize) != (width, height)
    {
        return Err(data_err(
            path,
            format!("expected a {width}×{height} 16-bit grey depth PNG"),
        ));
    }
    Ok(buf
        .chunks_exact(2)
        .map(|b| f32::from(u16::from_be_bytes([b[0], b[1]])) / 1000.0)
        .collect())
}

/// A finite number of a sidecar, or an error naming `what`.
pub fn number(v: &Value, path: &Path, what: &str) -> Result<f64> {
    v.as_f64()
        .filter(|x| x.is_finite())
        .ok_or_else(|| data_err(path, format!("{what} is not a finite number")))
}

/// One view read back as the camera sent it.
#[derive(Debug, Clone)]
pub struct Frame {
    /// The frame's header (size, intrinsics and camera pose from the sidecar).
    pub header: CameraFrameHeader,
    /// The frame slice: RGB8 then little-endian f32 depth (m).
    pub bytes: Vec<u8>,
    /// The view's sidecar (`Sidecar/<id>.json`).
    pub sidecar: Value,
    /// Where the sidecar was read from (for error messages).
    pub sidecar_path: PathBuf,
}

/// View `id` under `root`: its RGB and depth PNGs packed into the camera's
/// frame layout, with the header its sidecar describes.
pub fn read_frame(root: &Path, id: &str) -> Result<Frame> {
    let side_path = root.join("Sidecar").join(format!("{id}.json"));
    let text =
        std::fs::read_to_string(&side_path).map_err(|e| data_err(&side_path, e.to_string()))?;
    let side: Value =
        serde_json::from_str(&text).map_err(|e| data_err(&side_path, e.to_string()))?;
    let p = &side_path;
    let (w, h) = (
        number(&side["width"], p, "width")? as usize,
        number(&side["height"], p, "height")? as usize,
    );
    let k = &side["intrinsics"];
    let intrinsics = Intrinsics {
        fx: number(&k["fx"], p, "fx")?,
        fy: number(&k["fy"], p, "fy")?,
        cx: number(&k["cx"], p, "cx")?,
        cy: number(&k["cy"], p, "cy")?,
    };
    let pos = &side["camera_pose"]["position"];
    let q = &side["camera_pose"]["orientation_xyzw"];
    let t = DVec3::new(
        number(&pos[0], p, "position")?,
        number(&pos[1], p, "position")?,
        number(&pos[2], p, "position")?,
    );
    let r = DQuat::from_xyzw(
        number(&q[0], p, "orientation")?,
        number(&q[1], p, "orientation")?,
        number(&q[2], p, "orientation")?,
        number(&q[3], p, "orientation")?,
    );
    let camera_pose = Pose::from_affine(&DAffine3::from_rotation_translation(r, t));
    let header = CameraFrameHeader {
        seq: 1,
        ..CameraFrameHeader::rgbd(w as u32, h as u32, intrinsics, camera_pose)
    };
    let image = root.join("JPEGImages").join(format!("{id}.png"));
    let (iw, ih, rgb) = read_rgb(&image)?;
    if (iw, ih) != (w, h) {
        return Err(data_err(
            &image,
            format!("is {iw}×{ih}, the sidecar says {w}×{h}"),
        ));
    }
    let depth = read_depth(&root.join("Depth").join(format!("{id}.png")), w, h)?;
    let layout = FrameLayout::rgbd(w, h);
    let mut bytes = vec![0u8; layout.len()];
    bytes[layout.rgb.clone()].copy_from_slice(&rgb);
    for (d, z) in bytes[layout.depth.clone()].chunks_exact_mut(4).zip(&depth) {
        d.copy_from_slice(&z.to_le_bytes());
    }
    Ok(Frame {
        header,
        bytes,
        sidecar: side,
        sidecar_path: side_path,
    })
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
