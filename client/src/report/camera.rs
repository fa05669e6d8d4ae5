//! The camera's last picture in the report, with what perception made of it drawn on top:
//! each blob's long-axis box (green when it was read as one object, red and dashed when it was
//! ambiguous or fitted no class) and the ids it was matched to.

use crate::sight::Snapshot;
use base64::Engine;
use image::ImageEncoder;
use std::fmt::Write;

/// The picture as a PNG, base64-encoded for a `data:` URL.
fn png_base64(s: &Snapshot) -> anyhow::Result<String> {
    let f = &s.frame;
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png).write_image(
        &f.pixels,
        f.width,
        f.height,
        image::ExtendedColorType::L8,
    )?;
    Ok(base64::engine::general_purpose::STANDARD.encode(png))
}

/// A table point in the picture's pixel coordinates (pixel edges at integers).
fn at(s: &Snapshot, p: [f64; 2]) -> [f64; 2] {
    let [c, r] = s.frame.to_pixel(p);
    [c + 0.5, r + 0.5]
}

/// The section: the picture and the boxes, or a note when it cannot be encoded.
pub fn camera_svg(s: &Snapshot) -> String {
    let png = match png_base64(s) {
        Ok(png) => png,
        Err(e) => return format!("<p>The camera's picture could not be encoded: {e}</p>\n"),
    };
    let (w, h) = (s.frame.width, s.frame.height);
    let mut out = format!(
        "<svg viewBox=\"0 0 {w} {h}\" width=\"100%\" role=\"img\" aria-label=\"camera\"><image href=\"data:image/png;base64,{png}\" x=\"0\" y=\"0\" width=\"{w}\" height=\"{h}\" style=\"image-rendering:pixelated\"/>"
    );
    let stroke = (w.max(h) as f64 / 400.0).max(1.0);
    for b in &s.perception.blobs {
        let (colour, dash) = if b.ambiguous || b.class.is_none() {
            (
                "#d62728",
                format!(" stroke-dasharray=\"{0} {0}\"", 3.0 * stroke),
            )
        } else {
            ("#2ca02c", String::new())
        };
        let points: Vec<String> = b
            .corners
            .iter()
            .map(|c| {
                let [x, y] = at(s, *c);
                format!("{x:.1},{y:.1}")
            })
            .collect();
        let _ = write!(
            out,
            "<polygon points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"{stroke:.1}\"{dash}/>",
            points.join(" ")
        );
        let [x, y] = at(s, b.centre);
        let label = if b.members.is_empty() {
            "?".to_string()
        } else {
            b.members.join("+")
        };
        let _ = write!(
            out,
            "<text x=\"{x:.1}\" y=\"{y:.1}\" font-size=\"{:.0}\" text-anchor=\"middle\" fill=\"{colour}\">{}</text>",
            9.0 * stroke,
            super::esc(&label)
        );
    }
    out += "</svg>\n";
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use taskspace_domain::{Frame, Pose, Shape};
    use taskspace_perception::{Known, perceive};

    #[test]
    fn the_picture_is_embedded_and_each_blob_is_boxed_and_named() {
        let disk = Shape::Disk { radius: 0.05 };
        let table = taskspace_domain::Table {
            x_min: 0.0,
            x_max: 0.4,
            y_min: 0.0,
            y_max: 0.3,
        };
        let frame: Frame = taskspace_physics::render::render(
            &table,
            &[taskspace_physics::render::Painted {
                shape: &disk,
                pose: Pose::new(0.2, 0.15, 0.0),
                brightness: 200.0,
            }],
            0.002,
            &taskspace_physics::render::Lighting::default(),
            1,
        );
        let known = [Known {
            id: "plate-1".into(),
            class: "plate".into(),
            shape: disk,
            prior: Pose::new(0.2, 0.15, 0.0),
            movable: true,
        }];
        let perception = perceive(&frame, &known).unwrap();
        let svg = camera_svg(&Snapshot { frame, perception });
        assert!(svg.contains("data:image/png;base64,iVBOR"), "a PNG");
        assert_eq!(svg.matches("<polygon").count(), 1);
        assert!(svg.contains(">plate-1</text>") && svg.contains("#2ca02c"));
    }
}
