//! The report as a document (sections of paragraphs, figures, tables and
//! preformatted blocks), rendered to a self-contained `report.html` (inline
//! CSS, images beside it, no network), to a single-file `report.html`
//! (every image embedded as a `data:` URI) and to `report.md`.

use anyhow::Context;
use base64::Engine as _;
use std::path::Path;

/// One piece of a section.
#[derive(Clone, Debug)]
pub enum Block {
    Para(String),
    /// A figure: `plots/<stem>.png` (and `.svg`) with a caption.
    Figure {
        stem: String,
        caption: String,
    },
    Table {
        header: Vec<String>,
        rows: Vec<Vec<String>>,
    },
    /// A raster image without an SVG twin (a particle snapshot):
    /// `plots/<file>`, with a caption.
    Image {
        file: String,
        caption: String,
    },
    /// Preformatted text (provenance, scene).
    Pre(String),
    /// A highlighted note (quick mode, missing data).
    Note(String),
}

#[derive(Clone, Debug)]
pub struct Section {
    pub title: String,
    pub blocks: Vec<Block>,
}

impl Section {
    pub fn new(title: impl Into<String>) -> Self {
        Section { title: title.into(), blocks: Vec::new() }
    }
    pub fn para(&mut self, s: impl Into<String>) {
        self.blocks.push(Block::Para(s.into()));
    }
    pub fn note(&mut self, s: impl Into<String>) {
        self.blocks.push(Block::Note(s.into()));
    }
    pub fn figure(&mut self, stem: impl Into<String>, caption: impl Into<String>) {
        self.blocks.push(Block::Figure { stem: stem.into(), caption: caption.into() });
    }
    pub fn table(&mut self, header: &[&str], rows: Vec<Vec<String>>) {
        self.blocks.push(Block::Table { header: header.iter().map(|s| s.to_string()).collect(), rows });
    }
    pub fn image(&mut self, file: impl Into<String>, caption: impl Into<String>) {
        self.blocks.push(Block::Image { file: file.into(), caption: caption.into() });
    }
    pub fn pre(&mut self, s: impl Into<String>) {
        self.blocks.push(Block::Pre(s.into()));
    }
}

#[derive(Clone, Debug)]
pub struct Doc {
    pub title: String,
    /// Shown at the top, before the sections (e.g. the quick-mode notice).
    pub notes: Vec<String>,
    pub sections: Vec<Section>,
}

pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

const CSS: &str = "body{font-family:DejaVu Sans,Verdana,sans-serif;max-width:1000px;margin:2em auto;padding:0 1em;\
color:#222;line-height:1.45}h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}\
figure{margin:1.2em 0}figure img{max-width:100%;border:1px solid #ddd}figcaption{font-size:.92em;color:#444}\
table{border-collapse:collapse;margin:1em 0;font-size:.9em}td,th{border:1px solid #ccc;padding:.25em .5em;\
vertical-align:top}th{background:#f3f3f3}tr.fail td{background:#fde8e8}tr.pass td:first-child{color:#176b2c}\
pre{background:#f6f6f6;padding:.8em;overflow-x:auto;font-size:.82em}.note{background:#fff6d5;border-left:4px solid \
#e0b000;padding:.6em .9em}nav ul{columns:2}";

/// `file` as a `data:` URI (PNG or SVG, by its extension).
fn data_uri(file: &Path) -> anyhow::Result<String> {
    let bytes = std::fs::read(file).with_context(|| format!("cannot read {} to embed it", file.display()))?;
    let mime = match file.extension().and_then(|e| e.to_str()) {
        Some("svg") => "image/svg+xml",
        _ => "image/png",
    };
    Ok(format!("data:{mime};base64,{}", base64::engine::general_purpose::STANDARD.encode(bytes)))
}

impl Doc {
    /// The page with its images beside it, in `plots/`.
    pub fn to_html(&self) -> String {
        self.html(None).expect("a page that links its images reads no file")
    }

    /// The page with every image read from `plots` and embedded, so that
    /// the file alone shows them (the SVG twins stay in the folder).
    pub fn to_single_file_html(&self, plots: &Path) -> anyhow::Result<String> {
        self.html(Some(plots))
    }

    fn html(&self, embed: Option<&Path>) -> anyhow::Result<String> {
        let mut h = String::new();
        h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
        h.push_str(&format!("<title>{}</title>\n<style>{CSS}</style>\n</head>\n<body>\n", escape(&self.title)));
        h.push_str(&format!("<h1>{}</h1>\n", escape(&self.title)));
        for n in &self.notes {
            h.push_str(&format!("<p class=\"note\">{}</p>\n", escape(n)));
        }
        h.push_str("<nav><ul>\n");
        for (k, s) in self.sections.iter().enumerate() {
            h.push_str(&format!("<li><a href=\"#s{k}\">{}</a></li>\n", escape(&s.title)));
        }
        h.push_str("</ul></nav>\n");
        for (k, s) in self.sections.iter().enumerate() {
            h.push_str(&format!("<h2 id=\"s{k}\">{}</h2>\n", escape(&s.title)));
            for b in &s.blocks {
                match b {
                    Block::Para(p) => h.push_str(&format!("<p>{}</p>\n", escape(p))),
                    Block::Note(p) => h.push_str(&format!("<p class=\"note\">{}</p>\n", escape(p))),
                    Block::Figure { stem, caption } => match embed {
                        Some(dir) => h.push_str(&format!(
                            "<figure><img src=\"{u}\" alt=\"{c}\"><figcaption>{c}</figcaption></figure>\n",
                            u = data_uri(&dir.join(format!("{stem}.png")))?,
                            c = escape(caption)
                        )),
                        None => h.push_str(&format!(
                            "<figure><a href=\"plots/{s}.svg\"><img src=\"plots/{s}.png\" alt=\"{c}\"></a>\
                             <figcaption>{c} (<a href=\"plots/{s}.svg\">SVG</a>)</figcaption></figure>\n",
                            s = escape(stem),
                            c = escape(caption)
                        )),
                    },
                    Block::Table { header, rows } => {
                        let status = header.iter().position(|c| c == "result");
                        h.push_str("<table>\n<tr>");
                        for c in header {
                            h.push_str(&format!("<th>{}</th>", escape(c)));
                        }
                        h.push_str("</tr>\n");
                        for r in rows {
                            let class = match status.map(|i| r[i].as_str()) {
                                Some("FAIL") => " class=\"fail\"",
                                Some("PASS") => " class=\"pass\"",
                                _ => "",
                            };
                            h.push_str(&format!("<tr{class}>"));
                            for c in r {
                                h.push_str(&format!("<td>{}</td>", escape(c)));
                            }
                            h.push_str("</tr>\n");
                        }
                        h.push_str("</table>\n");
                    }
                    Block::Image { file, caption } => match embed {
                        Some(dir) => h.push_str(&format!(
                            "<figure><img src=\"{u}\" alt=\"{c}\"><figcaption>{c}</figcaption></figure>\n",
                            u = data_uri(&dir.join(file))?,
                            c = escape(caption)
                        )),
                        None => h.push_str(&format!(
                            "<figure><a href=\"plots/{f}\"><img src=\"plots/{f}\" alt=\"{c}\"></a>\
                             <figcaption>{c}</figcaption></figure>\n",
                            f = escape(file),
                            c = escape(caption)
                        )),
                    },
                    Block::Pre(p) => h.push_str(&format!("<pre>{}</pre>\n", escape(p))),
                }
            }
        }
        h.push_str("</body>\n</html>\n");
        Ok(h)
    }

    pub fn to_markdown(&self) -> String {
        let cell = |s: &str| s.replace('|', "\\|").replace('\n', " ");
        let mut m = format!("# {}\n\n", self.title);
        for n in &self.notes {
            m.push_str(&format!("> **Note:** {n}\n\n"));
        }
        for s in &self.sections {
            m.push_str(&format!("## {}\n\n", s.title));
            for b in &s.blocks {
                match b {
                    Block::Para(p) => m.push_str(&format!("{p}\n\n")),
                    Block::Note(p) => m.push_str(&format!("> **Note:** {p}\n\n")),
                    Block::Figure { stem, caption } => m.push_str(&format!(
                        "![{c}](plots/{stem}.png)\n\n*{c}* ([SVG](plots/{stem}.svg))\n\n",
                        c = caption
                    )),
                    Block::Table { header, rows } => {
                        m.push_str(&format!(
                            "| {} |\n",
                            header.iter().map(|c| cell(c)).collect::<Vec<_>>().join(" | ")
                        ));
                        m.push_str(&format!("|{}\n", " --- |".repeat(header.len())));
                        for r in rows {
                            m.push_str(&format!("| {} |\n", r.iter().map(|c| cell(c)).collect::<Vec<_>>().join(" | ")));
                        }
                        m.push('\n');
                    }
                    Block::Image { file, caption } => {
                        m.push_str(&format!("![{caption}](plots/{file})\n\n*{caption}*\n\n"))
                    }
                    Block::Pre(p) => m.push_str(&format!("```\n{p}\n```\n\n")),
                }
            }
        }
        m
    }

    /// Every `plots/<stem>` the document shows.
    pub fn figures(&self) -> Vec<&str> {
        self.sections
            .iter()
            .flat_map(|s| &s.blocks)
            .filter_map(|b| match b {
                Block::Figure { stem, .. } => Some(stem.as_str()),
                _ => None,
            })
            .collect()
    }
}
