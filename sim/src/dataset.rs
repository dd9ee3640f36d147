//! `duqim-sim dataset`: rendered views with annotations in the VMRD layout.
//!
//! ```text
//! OUT/JPEGImages/<id>.png        RGB (PNG, despite the VMRD folder name)
//! OUT/Depth/<id>.png             16-bit depth in millimetres (0 = no reading)
//! OUT/Grasp/<id>.png             16-bit grasp labels, four planes stacked (see below)
//! OUT/GraspObject/<id>.png       the same from each object's own geometry (LabelScope::Object)
//! OUT/Annotations/<id>.xml       Pascal VOC + VMRD relations
//! OUT/Sidecar/<id>.json          full adjacency, camera pose, intrinsics, visibility
//! OUT/ImageSets/Main/{trainval,test}.txt
//! ```
//! Each `<object>` has `name`, `bndbox` (visible pixels), `index` (the
//! scene's object id) and VMRD's manipulation-tree relations: `father` lists
//! the objects it rests directly on (they must stay until it is gone),
//! `children` the objects resting directly on it (to be removed first).
//! Only objects with at least `min_pixels` visible pixels are annotated.
//! Views look at the bin from camera poses the arm can reach (checked by IK).
//!
//! Grasp labels ([`crate::grasp_labels`]) are one 16-bit grey PNG `width` ×
//! `4·height`: rows of quality (·65535), then (cos 2θ + 1)/2, (sin 2θ + 1)/2
//! (·65535) and the opening (units of 10 µm). The sidecar lists whole grasp
//! rectangles (`grasps`: u, v, angle, length px, height px, opening m, object;
//! `grasps_object` for the object-only labels).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use duqim_shared::MAX_OBJECTS;
use duqim_shared::panda::{self, IkConfig, READY};
use duqim_shared::workcell::Workcell;
use glam::{DAffine3, DVec3};
use indicatif::{ProgressBar, ProgressStyle};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::camera::{CameraConfig, Frame, look_at, render};
use crate::error::{Result, SimError};
use crate::grasp_labels::{GraspLabels, LabelScope, grasp_labels};
use crate::scene::{BinGeometry, Family, ObjectFamily, generate_in};
use crate::world::World;

/// What to generate.
#[derive(Debug, Clone)]
pub struct DatasetConfig {
    /// Scene family.
    pub family: Family,
    /// Object families the scenes draw from (`default_catalogue()`, or a scene file's `[[catalogue]]`).
    pub catalogue: Vec<ObjectFamily>,
    /// Fewest and most objects per scene (`family.default_counts()`, or a scene file's).
    pub counts: (usize, usize),
    /// Number of scenes.
    pub scenes: usize,
    /// Views per scene.
    pub views: usize,
    /// Seed of the first scene; scene `k` uses `seed + k`.
    pub seed: u64,
    /// Output folder.
    pub out: PathBuf,
    /// Share of scenes in the test split (by scene, never by view).
    pub test_fraction: f64,
    /// Camera.
    pub camera: CameraConfig,
    /// Smallest visible area (px) for an object to be annotated.
    pub min_pixels: usize,
    /// Show a progress bar.
    pub progress: bool,
    /// The cell the scenes stand in.
    pub cell: Workcell,
}

/// One annotated view (what the files hold).
#[derive(Debug, Clone, PartialEq)]
pub struct ViewAnnotation {
    /// Image id (file stem).
    pub id: String,
    /// Annotated objects: (scene index, [x_min, y_min, x_max, y_max]).
    pub objects: Vec<(usize, [u32; 4])>,
    /// `support[i][j]`: scene object i rests directly on j.
    pub support: Vec<Vec<u8>>,
}

/// A reachable camera pose looking into the bin.
fn view_pose(rng: &mut ChaCha8Rng, bin: &BinGeometry) -> Option<DAffine3> {
    let cfg = IkConfig::default();
    for _ in 0..50 {
        let target = DVec3::new(
            f64::from(bin.centre.x) + rng.random_range(-0.05..0.05),
            f64::from(bin.centre.y) + rng.random_range(-0.06..0.06),
            f64::from(bin.centre.z) + 0.03,
        );
        let distance = rng.random_range(0.35..0.55);
        let elevation = rng.random_range(50f64..88.0).to_radians();
        let azimuth = rng.random_range(0.0..std::f64::consts::TAU);
        let eye = target
            + distance
                * DVec3::new(
                    elevation.cos() * azimuth.cos(),
                    elevation.cos() * azimuth.sin(),
                    elevation.sin(),
                );
        let pose = look_at(eye, target);
        // Reachable? The camera rides on the flange.
        let tcp = pose * panda::flange_to_camera().inverse() * panda::flange_to_tcp();
        if panda::solve_ik(&tcp, &READY, &cfg).is_ok() {
            return Some(pose);
        }
    }
    None
}

/// Visible-pixel boxes of objects with at least `min_pixels` pixels.
fn boxes(frame: &Frame, n: usize, min_pixels: usize) -> Vec<(usize, [u32; 4])> {
    let mut bb = vec![[u32::MAX, u32::MAX, 0u32, 0u32]; n];
    let mut count = vec![0usize; n];
    for (px, &l) in frame.labels.iter().enumerate() {
        if l == 0 || usize::from(l) > n {
            continue;
        }
        let i = usize::from(l) - 1;
        let (u, v) = (
            (px % frame.width as usize) as u32,
            (px / frame.width as usize) as u32,
        );
        let b = &mut bb[i];
        *b = [b[0].min(u), b[1].min(v), b[2].max(u), b[3].max(v)];
        count[i] += 1;
    }
    (0..n)
        .filter(|&i| count[i] >= min_pixels)
        .map(|i| (i, bb[i]))
        .collect()
}

fn xml(view: &ViewAnnotation, names: &[String], frame: &Frame) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<annotation>\n  <folder>duqim-sim</folder>\n  <filename>{}.png</filename>",
        view.id
    );
    let _ = writeln!(
        s,
        "  <size>\n    <width>{}</width>\n    <height>{}</height>\n    <depth>3</depth>\n  </size>",
        frame.width, frame.height
    );
    let visible: Vec<usize> = view.objects.iter().map(|o| o.0).collect();
    for &(i, b) in &view.objects {
        let fathers: Vec<String> = visible
            .iter()
            .filter(|&&j| view.support[i][j] != 0)
            .map(|j| j.to_string())
            .collect();
        let children: Vec<String> = visible
            .iter()
            .filter(|&&j| view.support[j][i] != 0)
            .map(|j| j.to_string())
            .collect();
        let _ = writeln!(
            s,
            "  <object>\n    <name>{}</name>\n    <index>{i}</index>\n    <difficult>0</difficult>\n    \
             <bndbox>\n      <xmin>{}</xmin>\n      <ymin>{}</ymin>\n      <xmax>{}</xmax>\n      <ymax>{}</ymax>\n    </bndbox>\n    \
             <father>{}</father>\n    <children>{}</children>\n  </object>",
            escape(&names[i]),
            b[0] + 1,
            b[1] + 1,
            b[2] + 1,
            b[3] + 1,
            fathers
                .iter()
                .map(|f| format!("<num>{f}</num>"))
                .collect::<String>(),
            children
                .iter()
                .map(|c| format!("<num>{c}</num>"))
                .collect::<String>(),
        );
    }
    s.push_str("</annotation>\n");
    s
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn write_depth_png(frame: &Frame, path: &Path) -> std::io::Result<()> {
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut enc = png::Encoder::new(file, frame.width, frame.height);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Sixteen);
    let mut writer = enc.write_header().map_err(std::io::Error::other)?;
    let bytes: Vec<u8> = frame
        .depth
        .iter()
        .flat_map(|&d| ((d * 1000.0).round().clamp(0.0, 65535.0) as u16).to_be_bytes())
        .collect();
    writer
        .write_image_data(&bytes)
        .map_err(std::io::Error::other)?;
    Ok(())
}

/// The labels as one 16-bit PNG of four stacked planes (module docs).
fn write_grasp_png(labels: &GraspLabels, path: &Path) -> std::io::Result<()> {
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut enc = png::Encoder::new(file, labels.width, 4 * labels.height);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Sixteen);
    let mut writer = enc.write_header().map_err(std::io::Error::other)?;
    let unit = |x: f32| ((x.clamp(0.0, 1.0) * 65535.0).round() as u16).to_be_bytes();
    let cos2 = labels
        .angle
        .iter()
        .map(|a| unit(0.5 * ((2.0 * a).cos() + 1.0)));
    let sin2 = labels
        .angle
        .iter()
        .map(|a| unit(0.5 * ((2.0 * a).sin() + 1.0)));
    let bytes: Vec<u8> = labels
        .quality
        .iter()
        .map(|&q| unit(q))
        .chain(cos2)
        .chain(sin2)
        .chain(
            labels
                .opening
                .iter()
                .map(|w| ((w * 1e5).round().clamp(0.0, 65535.0) as u16).to_be_bytes()),
        )
        .flatten()
        .collect();
    writer
        .write_image_data(&bytes)
        .map_err(std::io::Error::other)?;
    Ok(())
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io {
        path: path.to_owned(),
        source,
    }
}

/// The sidecar's rows of whole grasps: u, v, angle, length px, height px, opening m, object.
fn rects(labels: &GraspLabels) -> Vec<serde_json::Value> {
    labels
        .rectangles
        .iter()
        .map(|g| {
            serde_json::json!([
                g.rect.u,
                g.rect.v,
                g.rect.angle,
                g.rect.length,
                g.rect.height,
                g.width,
                g.object
            ])
        })
        .collect()
}

/// Renders and writes one scene's views; returns their annotations.
fn scene_views(cfg: &DatasetConfig, k: usize) -> Result<Vec<ViewAnnotation>> {
    let seed = cfg.seed + k as u64;
    let scene = generate_in(&cfg.cell, cfg.family, seed, &cfg.catalogue, cfg.counts)?;
    let mut world = World::new(&scene)?;
    let truth = world.ground_truth();
    let snapshot = world.snapshot();
    let n = scene.objects.len().min(MAX_OBJECTS);
    let support: Vec<Vec<u8>> = (0..n).map(|i| truth.support[i][..n].to_vec()).collect();
    let names: Vec<String> = scene
        .objects
        .iter()
        .map(|o| o.spec.family.clone())
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xD5EE_D5EE);
    let mut out = Vec::with_capacity(cfg.views);
    for v in 0..cfg.views {
        let pose = view_pose(&mut rng, &BinGeometry::of(&cfg.cell.bin)).ok_or_else(|| {
            SimError::ImpossibleScene("no reachable camera view into the bin".into())
        })?;
        let frame = render(&snapshot, &pose, &cfg.camera, seed * 1000 + v as u64);
        let id = format!("{}_{seed:06}_{v:02}", cfg.family.name());
        let view = ViewAnnotation {
            id: id.clone(),
            objects: boxes(&frame, n, cfg.min_pixels),
            support: support.clone(),
        };
        let img = cfg.out.join("JPEGImages").join(format!("{id}.png"));
        crate::camera::write_png(&frame, &img).map_err(io(&img))?;
        let dp = cfg.out.join("Depth").join(format!("{id}.png"));
        write_depth_png(&frame, &dp).map_err(io(&dp))?;
        let labels = grasp_labels(
            &snapshot,
            &cfg.cell.bin,
            &pose,
            &cfg.camera,
            &frame,
            n,
            LabelScope::Scene,
        );
        let gp = cfg.out.join("Grasp").join(format!("{id}.png"));
        write_grasp_png(&labels, &gp).map_err(io(&gp))?;
        let own = grasp_labels(
            &snapshot,
            &cfg.cell.bin,
            &pose,
            &cfg.camera,
            &frame,
            n,
            LabelScope::Object,
        );
        let op = cfg.out.join("GraspObject").join(format!("{id}.png"));
        write_grasp_png(&own, &op).map_err(io(&op))?;
        let xp = cfg.out.join("Annotations").join(format!("{id}.xml"));
        std::fs::write(&xp, xml(&view, &names, &frame)).map_err(io(&xp))?;
        let q = glam::DQuat::from_mat3(&pose.matrix3);
        let sidecar = serde_json::json!({
            "id": id,
            "family": cfg.family.name(),
            "scene_seed": seed,
            "width": frame.width,
            "height": frame.height,
            "intrinsics": {"fx": cfg.camera.intrinsics.fx, "fy": cfg.camera.intrinsics.fy,
                           "cx": cfg.camera.intrinsics.cx, "cy": cfg.camera.intrinsics.cy},
            "camera_pose": {"position": pose.translation.to_array(), "orientation_xyzw": q.to_array()},
            "depth": format!("Depth/{id}.png"),
            "depth_unit": "mm",
            "objects": names,
            "annotated": view.objects.iter().map(|o| o.0).collect::<Vec<_>>(),
            "boxes": view.objects.iter().map(|o| o.1).collect::<Vec<_>>(),
            "visible_fraction": frame.visible_fraction,
            "adjacency": support,
            "grasp_map": format!("Grasp/{id}.png"),
            "grasps": rects(&labels),
            "grasp_map_object": format!("GraspObject/{id}.png"),
            "grasps_object": rects(&own),
        });
        let sp = cfg.out.join("Sidecar").join(format!("{id}.json"));
        std::fs::write(&sp, sidecar.to_string()).map_err(io(&sp))?;
        out.push(view);
    }
    Ok(out)
}

/// Generates the whole data set; scenes render in parallel.
pub fn generate_dataset(cfg: &DatasetConfig) -> Result<Vec<ViewAnnotation>> {
    if cfg.scenes == 0 || cfg.views == 0 {
        return Err(SimError::Config(
            "--scenes and --views must be at least 1".into(),
        ));
    }
    if !(0.0..=1.0).contains(&cfg.test_fraction) {
        return Err(SimError::Config(format!(
            "--test-fraction {} must be in [0, 1]",
            cfg.test_fraction
        )));
    }
    for sub in [
        "JPEGImages",
        "Depth",
        "Grasp",
        "GraspObject",
        "Annotations",
        "Sidecar",
        "ImageSets/Main",
    ] {
        let d = cfg.out.join(sub);
        std::fs::create_dir_all(&d).map_err(io(&d))?;
    }
    let bar = if cfg.progress {
        ProgressBar::new(cfg.scenes as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} scenes, {eta} left")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_prefix(cfg.family.name());
    let per_scene: Vec<Result<Vec<ViewAnnotation>>> = (0..cfg.scenes)
        .into_par_iter()
        .map(|k| {
            let r = scene_views(cfg, k);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish();
    let mut trainval = String::new();
    let mut test = String::new();
    let mut all = Vec::new();
    let n_test = (cfg.scenes as f64 * cfg.test_fraction).round() as usize;
    for (k, views) in per_scene.into_iter().enumerate() {
        // The last scenes (highest seeds) form the test split.
        let target = if k >= cfg.scenes - n_test {
            &mut test
        } else {
            &mut trainval
        };
        for v in views? {
            target.push_str(&v.id);
            target.push('\n');
            all.push(v);
        }
    }
    for (name, body) in [("trainval", &trainval), ("test", &test)] {
        let p = cfg.out.join("ImageSets/Main").join(format!("{name}.txt"));
        std::fs::write(&p, body).map_err(io(&p))?;
    }
    Ok(all)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_the_vmrd_layout_with_relations_from_ground_truth() {
        let out = std::env::temp_dir().join(format!("duqim-dataset-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let cfg = DatasetConfig {
            family: Family::Orderly,
            catalogue: crate::scene::default_catalogue(),
            counts: Family::Orderly.default_counts(),
            scenes: 3,
            views: 2,
            seed: 100,
            out: out.clone(),
            test_fraction: 0.34,
            camera: CameraConfig::d435_like(160, 120),
            min_pixels: 10,
            progress: false,
            cell: Workcell::STANDARD,
        };
        let views = generate_dataset(&cfg).unwrap();
        assert_eq!(views.len(), 6);
        let test = std::fs::read_to_string(out.join("ImageSets/Main/test.txt")).unwrap();
        let trainval = std::fs::read_to_string(out.join("ImageSets/Main/trainval.txt")).unwrap();
        assert_eq!(test.lines().count(), 2, "one scene's views");
        assert_eq!(trainval.lines().count(), 4);
        let mut relations = 0;
        let mut labelled = 0;
        for v in &views {
            assert!(
                out.join("JPEGImages")
                    .join(format!("{}.png", v.id))
                    .exists()
            );
            assert!(out.join("Depth").join(format!("{}.png", v.id)).exists());
            let file =
                std::fs::File::open(out.join("Grasp").join(format!("{}.png", v.id))).unwrap();
            let mut reader = png::Decoder::new(std::io::BufReader::new(file))
                .read_info()
                .unwrap();
            let mut buf = vec![0u8; reader.output_buffer_size().unwrap()];
            let info = reader.next_frame(&mut buf).unwrap();
            assert_eq!((info.width, info.height), (160, 4 * 120));
            labelled += buf[..2 * 160 * 120]
                .chunks_exact(2)
                .filter(|q| q[0] != 0 || q[1] != 0)
                .count();
            let xml =
                std::fs::read_to_string(out.join("Annotations").join(format!("{}.xml", v.id)))
                    .unwrap();
            assert_eq!(xml.matches("<object>").count(), v.objects.len());
            // Every father entry is a ground-truth support among annotated objects.
            for &(i, b) in &v.objects {
                assert!(b[0] <= b[2] && b[1] <= b[3]);
                for &(j, _) in &v.objects {
                    if v.support[i][j] != 0 {
                        relations += 1;
                    }
                }
            }
            let side: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(out.join("Sidecar").join(format!("{}.json", v.id)))
                    .unwrap(),
            )
            .unwrap();
            assert_eq!(
                side["adjacency"].as_array().unwrap().len(),
                side["objects"].as_array().unwrap().len()
            );
        }
        assert!(relations > 0, "orderly scenes show stacking relations");
        assert!(labelled > 50, "orderly scenes have grasps ({labelled} px)");
        // Deterministic: the same config gives the same annotations.
        let again = generate_dataset(&cfg).unwrap();
        assert_eq!(again, views);
        let _ = std::fs::remove_dir_all(&out);
    }
}
