//! gpsd's own regression logs through our readers, against gpsd's decode of the same logs: a
//! subset of gpsd's `test/daemon/` corpus (tests/data/gpsd-corpus/, its README says which and
//! why), each log with its `.chk`, the JSON gpsd made of it. No gpsd needed.
//!
//! Checked per log: every line lands in exactly one counter of the GNSS reader and of the
//! compass reader; every gpsd TPV with a speed and a track is one of the GNSS reader's fixes
//! (same UTC time, speed, course), and every such fix of ours is one of gpsd's, bar the cases
//! listed in [`KNOWN`] with the reason (a listed case that no longer happens fails too); every
//! heading sentence carrying a usable heading gives one and no other line does; gpsd's ATT
//! headings are among ours; gpsd's own JSON lines go through our gpsd reader.

use attituded::protocol::compass::{
    self, CompassCorrection, CompassError, CompassReader, Heading, HeadingKind,
};
use attituded::protocol::gnss::{GnssError, GnssReader, GnssReport, decode_gpsd};
use serde_json::Value;

/// gpsd writes speeds to 1 mm/s, tracks to 1e-4 deg, times to 1 ms, headings to 1e-3 deg.
const SPEED_TOL_MPS: f64 = 0.01;
const TRACK_TOL_DEG: f64 = 0.1;
const TIME_TOL_S: f64 = 0.01;
const HEADING_TOL_DEG: f64 = 0.001;

/// 1024 GPS weeks, s: the GPS week-number rollover period.
const ROLLOVER_S: f64 = 1024.0 * 7.0 * 86_400.0;

/// Which side has a speed-and-track report that the other has not.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Side {
    /// A gpsd TPV with speed and track, none of ours alike.
    Gpsd,
    /// A fix of ours with speed and track, no gpsd TPV alike.
    Ours,
    /// A sentence gpsd took (it is echoed in the `.chk`) that our GNSS reader refuses (not as
    /// unsupported: a bad field, checksum or form).
    Refused,
}

/// Where a known difference is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum At {
    /// The gpsd TPVs of this `time`, as gpsd writes it.
    Time(&'static str),
    /// The gpsd TPV on this line of the `.chk` (one without a time).
    ChkLine(usize),
    /// Our fixes on these lines of the log, first to last; each of them must differ.
    Lines(usize, usize),
    /// gpsd TPVs whose track is none of the receiver's courses and whose `magtrack` is an HDG
    /// or HDM heading of the log; and our fixes whose time has no other gpsd TPV with a speed
    /// and a track (or none at all).
    TrackFromHeading,
    /// VTG lines whose knots and km/h fields disagree by more than the tolerance: gpsd's speed
    /// is the knots field's, ours the km/h field's (course and time alike).
    VtgKnots,
    /// Our RMC fixes whose cycle has a VTG of another speed or course, which gpsd reports
    /// (at the RMC's time) instead.
    RmcVtgDisagree,
}

/// A known difference between gpsd's decode and ours.
struct Known {
    log: &'static str,
    side: Side,
    at: At,
    reason: &'static str,
}

const KNOWN: &[Known] = &[
    Known {
        log: "april6_2019.log",
        side: Side::Gpsd,
        at: At::ChkLine(4),
        reason: "gpsd reads the speed and track of an RMC whose date field is \"2208-1\" (a \
                 Telit after the 2019 week rollover) and reports them without a time; our \
                 reader refuses the line (bad date)",
    },
    Known {
        log: "april6_2019.log",
        side: Side::Refused,
        at: At::Lines(15, 15),
        reason: "that RMC, `$GPRMC,000231.099,A,...,0.15,212.28,2208-1,,,A*73`: the date \
                 field is not ddmmyy",
    },
    Known {
        log: "april6_2019.log",
        side: Side::Gpsd,
        at: At::Time("1999-08-22T00:02:31.420Z"),
        reason: "RMC date 220899: gpsd reads 1999-08-22, our reader 2099-08-22 (two-digit \
                 years are 2000-2099)",
    },
    Known {
        log: "april6_2019.log",
        side: Side::Ours,
        at: At::Lines(16, 16),
        reason: "the same RMC, dated 2099-08-22 by our reader and 1999-08-22 by gpsd",
    },
    Known {
        log: "bundg_zeus_9.log",
        side: Side::Gpsd,
        at: At::TrackFromHeading,
        reason: "in many of the chartplotter's cycles gpsd's track is the HDG heading (its \
                 magtrack) less its variation, a true heading with the variation's sign wrong \
                 and not a course over ground, and its speed often one it derives from the \
                 cycle's GGA and GLL positions (0.291 m/s at 5.6 knots)",
    },
    Known {
        log: "bundg_zeus_9.log",
        side: Side::Ours,
        at: At::TrackFromHeading,
        reason: "the RMC and VTG courses of the cycles that gpsd reports only with such a \
                 track, or with none",
    },
    Known {
        log: "bundg_zeus_9.log",
        side: Side::Gpsd,
        at: At::VtgKnots,
        reason: "VTGs such as `$GPVTG,237.9,T,236.5,M,6.2,N,11.4,K,A`, whose knots and km/h \
                 disagree (3.190 and 3.167 m/s): gpsd takes the knots, our reader the km/h",
    },
    Known {
        log: "bundg_zeus_9.log",
        side: Side::Ours,
        at: At::VtgKnots,
        reason: "the same VTGs, our speed from their km/h field",
    },
    Known {
        log: "bundg_zeus_9.log",
        side: Side::Ours,
        at: At::RmcVtgDisagree,
        reason: "RMCs whose cycle's VTG says otherwise (`$GPRMC,094855,...,6.3,232.6,...` and \
                 `$GPVTG,222.3,T,220.9,M,6.6,N,12.2,K,A`): gpsd reports the VTG's",
    },
    Known {
        log: "gp-320fw-2019-04-07-coldboot.log",
        side: Side::Ours,
        at: At::Lines(21, 21),
        reason: "the first line of the log, a VTG before any GGA or RMC: gpsd reports no \
                 speed from it (and its 000.0 knots and 0000.1 km/h disagree)",
    },
    Known {
        log: "gp-320fw-2019-04-07-coldboot.log",
        side: Side::Ours,
        at: At::Lines(30, 30),
        reason: "VTG with 000.1 knots and 0000.1 km/h (0.051 and 0.028 m/s): our reader \
                 takes the km/h field, gpsd the knots (the RMC before it says 000.1 knots)",
    },
    Known {
        log: "hemi.log",
        side: Side::Ours,
        at: At::Lines(684, 733),
        reason: "VTG with FAA mode A while the GGA says quality 1 with 00 satellites: gpsd \
                 says no fix (mode 1) and drops the speed; our reader takes the VTG's mode",
    },
    Known {
        log: "motorola-t805.log",
        side: Side::Ours,
        at: At::Lines(31, 31),
        reason: "the first valid RMC after the cold start: gpsd reports that cycle once, on \
                 its GGA, without a time, speed or track",
    },
    Known {
        log: "ublox-lea-4h.log",
        side: Side::Ours,
        at: At::Lines(110, 111),
        reason: "the log's last cycle (RMC, VTG): gpsd reports a cycle when the next one \
                 starts, and the log ends first",
    },
    Known {
        log: "ublox-lea-4s.log",
        side: Side::Ours,
        at: At::Lines(29, 30),
        reason: "the log's last cycle (RMC, VTG): gpsd reports a cycle when the next one \
                 starts, and the log ends first",
    },
];

/// Logs whose fixes gpsd dates otherwise than the receiver: gpsd's time is ours plus one of
/// these offsets, s, with the reason. Each offset other than 0 must be needed by some match.
const TIME_OFFSETS: &[(&str, &[f64], &str)] = &[(
    "rst39.log",
    &[ROLLOVER_S],
    "RMC and ZDA say 2014-02-19; gpsd reports 2033-10-05, 1024 weeks on (its week-rollover \
     correction); our reader takes the date as sent",
)];

fn corpus_dir() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/gpsd-corpus")
}

/// The vendored logs, sorted.
fn logs() -> Vec<std::path::PathBuf> {
    let mut logs: Vec<std::path::PathBuf> = std::fs::read_dir(corpus_dir())
        .expect("tests/data/gpsd-corpus")
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "log"))
        .collect();
    logs.sort();
    logs
}

/// One of our GNSS reports with a speed and a track.
#[derive(Debug)]
struct Fix {
    /// 1-based line of the log.
    line: usize,
    report: GnssReport,
    speed: f64,
    track: f64,
    /// For a report without a time (VTG): the times our reader gave last before it and first
    /// after it, between which its cycle lies.
    around: [Option<f64>; 2],
    /// A VTG's knots field, m/s, as the test reads it.
    vtg_knots_mps: Option<f64>,
}

/// One gpsd TPV with a speed and a track.
#[derive(Debug)]
struct Tpv {
    /// 1-based line of the `.chk`.
    chk_line: usize,
    time: Option<String>,
    time_s: Option<f64>,
    speed: f64,
    track: f64,
    magtrack: Option<f64>,
}

/// Degrees between two directions, either way round.
fn angle_between(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// Whether gpsd's TPV is of our fix's time: the same UTC time (`shift_s` added to ours), or,
/// for a fix without a time, one between the times our reader gave around it. A TPV without a
/// time goes only with a fix without one.
fn same_time_shifted(fix: &Fix, tpv: &Tpv, shift_s: f64) -> bool {
    let Some(theirs) = tpv.time_s else {
        return fix.report.time_unix_s.is_none();
    };
    match (fix.report.time_unix_s, fix.around) {
        (Some(t), _) => (t + shift_s - theirs).abs() <= TIME_TOL_S,
        (None, [before, after]) => {
            before.is_none_or(|t| t + shift_s - TIME_TOL_S <= theirs)
                && after.is_none_or(|t| theirs <= t + shift_s + TIME_TOL_S)
        }
    }
}

/// [`same_time_shifted`] with any of `offsets_s`.
fn same_time(fix: &Fix, tpv: &Tpv, offsets_s: &[f64]) -> bool {
    offsets_s.iter().any(|&s| same_time_shifted(fix, tpv, s))
}

/// Whether our fix and gpsd's TPV say the same: time, speed and course.
fn alike(fix: &Fix, tpv: &Tpv, offsets_s: &[f64]) -> bool {
    (fix.speed - tpv.speed).abs() <= SPEED_TOL_MPS
        && angle_between(fix.track, tpv.track) <= TRACK_TOL_DEG
        && same_time(fix, tpv, offsets_s)
}

/// Whether gpsd's track came from the heading: its `magtrack` is an HDG or HDM heading of the
/// log (`magnetic`), and its track none of the courses our reader decoded (`courses`), to
/// gpsd's precision.
fn track_from_heading(tpv: &Tpv, magnetic: &[f64], courses: &[f64]) -> bool {
    tpv.magtrack.is_some_and(|m| {
        magnetic
            .iter()
            .any(|&h| angle_between(h, m) <= HEADING_TOL_DEG)
    }) && !courses
        .iter()
        .any(|&c| angle_between(c, tpv.track) <= HEADING_TOL_DEG)
}

/// The knots field of a VTG line (`$--VTG,track,T,magnetic,M,knots,N,kmh,K[,mode]*hh`), m/s.
fn vtg_knots_mps(line: &[u8]) -> Option<f64> {
    let text = std::str::from_utf8(line).ok()?;
    let body = &text[text.rfind('$')?..];
    let fields: Vec<&str> = body.split(['*', ',']).collect();
    if !fields[0].ends_with("VTG") {
        return None;
    }
    let knots: f64 = fields.get(5)?.parse().ok()?;
    Some(knots * 1852.0 / 3600.0)
}

/// Whether our VTG fix and gpsd's TPV agree but for gpsd's speed being the VTG's knots.
fn knots_not_kmh(fix: &Fix, tpv: &Tpv, offsets_s: &[f64]) -> bool {
    fix.vtg_knots_mps.is_some_and(|knots| {
        (knots - tpv.speed).abs() <= SPEED_TOL_MPS
            && (knots - fix.speed).abs() > SPEED_TOL_MPS
            && angle_between(fix.track, tpv.track) <= TRACK_TOL_DEG
            && same_time(fix, tpv, offsets_s)
    })
}

/// Whether our VTG fix `vtg` (no time) is of the cycle at `t`: between the times around it.
fn in_cycle(vtg: &Fix, t: f64) -> bool {
    let [before, after] = vtg.around;
    vtg.report.time_unix_s.is_none()
        && before.is_none_or(|b| b - TIME_TOL_S <= t)
        && after.is_none_or(|a| t <= a + TIME_TOL_S)
}

/// What the compass reader must make of a line: `Some(kind)` for a heading sentence (HDT,
/// THS, HDG, HDM from any talker, or PASHR) with a right checksum and a heading in [0, 360]
/// that it does not say is invalid (THS mode `V`, PASHR GNSS quality 0); `None` otherwise.
fn expected_heading(line: &[u8]) -> Option<HeadingKind> {
    let start = line.iter().rposition(|&b| b == b'$')?;
    let text = std::str::from_utf8(&line[start + 1..]).ok()?;
    let (body, hex) = text.rsplit_once('*')?;
    let sum = body.bytes().fold(0u8, |c, b| c ^ b);
    if hex.len() != 2 || u8::from_str_radix(hex, 16).ok()? != sum {
        return None;
    }
    let fields: Vec<&str> = body.split(',').collect();
    let kind = match fields[0] {
        "PASHR" => HeadingKind::Pashr,
        a if a.len() == 5 && !a.starts_with('P') => match &a[2..] {
            "HDT" => HeadingKind::Hdt,
            "THS" => HeadingKind::Ths,
            "HDG" => HeadingKind::Hdg,
            "HDM" => HeadingKind::Hdm,
            _ => return None,
        },
        _ => return None,
    };
    let field = |i: usize| fields.get(i + 1).copied().unwrap_or_default();
    let heading = if kind == HeadingKind::Pashr {
        field(1)
    } else {
        field(0)
    };
    let in_range = heading
        .parse::<f64>()
        .is_ok_and(|h| (0.0..=360.0).contains(&h));
    let invalid = match kind {
        HeadingKind::Ths => field(1) == "V",
        HeadingKind::Pashr => field(9) == "0",
        _ => false,
    };
    (in_range && !invalid).then_some(kind)
}

/// What one log gave.
#[derive(Default)]
struct Figures {
    lines: usize,
    fixes: usize,
    fixes_matched: usize,
    tpvs: usize,
    tpvs_matched: usize,
    listed: usize,
    refused_by_both: usize,
    headings: usize,
    gpsd_headings: usize,
    gpsd_headings_matched: usize,
    json_lines: usize,
}

impl Figures {
    fn add(&mut self, f: &Figures) {
        self.lines += f.lines;
        self.fixes += f.fixes;
        self.fixes_matched += f.fixes_matched;
        self.tpvs += f.tpvs;
        self.tpvs_matched += f.tpvs_matched;
        self.listed += f.listed;
        self.refused_by_both += f.refused_by_both;
        self.headings += f.headings;
        self.gpsd_headings += f.gpsd_headings;
        self.gpsd_headings_matched += f.gpsd_headings_matched;
        self.json_lines += f.json_lines;
    }

    fn summary(&self) -> String {
        format!(
            "{} lines; ours {} fixes with speed+track ({} in gpsd); gpsd {} TPVs with \
             speed+track ({} matched); {} listed; {} refused by gpsd and us; {} headings \
             (gpsd ATT {}, {} among ours); {} gpsd JSON lines",
            self.lines,
            self.fixes,
            self.fixes_matched,
            self.tpvs,
            self.tpvs_matched,
            self.listed,
            self.refused_by_both,
            self.headings,
            self.gpsd_headings,
            self.gpsd_headings_matched,
            self.json_lines,
        )
    }
}

/// Runs one log and its `.chk`; problems go to `failures`, and each [`KNOWN`] entry's uses to
/// `uses` (by index).
fn run_log(path: &std::path::Path, failures: &mut Vec<String>, uses: &mut [usize]) -> Figures {
    let name = path.file_name().and_then(|n| n.to_str()).expect("log name");
    let bytes = std::fs::read(path).expect("read log");
    let mut fig = Figures::default();
    let mut gnss = GnssReader::new();
    let mut compass_reader = CompassReader::new(CompassCorrection::default());
    let mut fixes: Vec<Fix> = Vec::new();
    let mut headings: Vec<Heading> = Vec::new();
    // HDG and HDM headings as sent (magnetic, no correction).
    let mut magnetic: Vec<f64> = Vec::new();
    let mut last_time: Option<f64> = None;
    // Each line's sentence (from its last `$`, else `!`) and our GNSS reader's error, if any.
    let mut outcomes: Vec<(usize, String, Option<GnssError>)> = Vec::new();

    let pieces: Vec<&[u8]> = bytes.split(|&b| b == b'\n').collect();
    // The piece after the last LF is empty (every log ends with one).
    let complete = pieces.len() - usize::from(pieces.last().is_some_and(|p| p.is_empty()));
    for (i, piece) in pieces[..complete].iter().enumerate() {
        let line_no = i + 1;
        if piece.starts_with(b"#") {
            continue;
        }
        let line = piece.strip_suffix(b"\r").unwrap_or(piece);
        let mut fed = line.to_vec();
        fed.extend_from_slice(b"\r\n");
        let mut g: Vec<Result<GnssReport, GnssError>> = Vec::new();
        gnss.push(&fed, |r| g.push(r));
        let mut c: Vec<Result<Heading, CompassError>> = Vec::new();
        compass_reader.push(&fed, |r| c.push(r));
        let show = String::from_utf8_lossy(line);
        if line.is_empty() {
            if !g.is_empty() || !c.is_empty() {
                failures.push(format!("{name}:{line_no}: a blank line gave {g:?} {c:?}"));
            }
            continue;
        }
        fig.lines += 1;
        if g.len() != 1 || c.len() != 1 {
            failures.push(format!(
                "{name}:{line_no}: {} GNSS and {} compass results for {show:?}",
                g.len(),
                c.len()
            ));
        }
        let sentence = show
            .rfind('$')
            .or_else(|| show.rfind('!'))
            .map_or(&show[..], |i| &show[i..])
            .trim_end()
            .to_owned();
        for r in g {
            match r {
                Ok(report) => {
                    outcomes.push((line_no, sentence.clone(), None));
                    if let Some(t) = report.time_unix_s {
                        // The first time after the fixes without one that precede it.
                        for fix in fixes.iter_mut().rev() {
                            if fix.report.time_unix_s.is_some() || fix.around[1].is_some() {
                                break;
                            }
                            fix.around[1] = Some(t);
                        }
                    }
                    if let (Some(speed), Some(track)) = (report.speed_mps, report.track_deg) {
                        fixes.push(Fix {
                            line: line_no,
                            report,
                            speed,
                            track,
                            around: [last_time, None],
                            vtg_knots_mps: vtg_knots_mps(line),
                        });
                    }
                    last_time = report.time_unix_s.or(last_time);
                }
                Err(e) => outcomes.push((line_no, sentence.clone(), Some(e))),
            }
        }
        let expected = expected_heading(line);
        for r in c {
            match (&r, expected) {
                (Ok(h), Some(kind)) if h.kind == kind => {
                    headings.push(*h);
                    if !kind.is_true() {
                        let start = show.rfind('$').expect("a heading sentence has a $");
                        let sentence =
                            compass::decode_sentence(&show[start..]).expect("decoded once");
                        magnetic.push(sentence.heading_deg);
                    }
                }
                (Err(_), None) => {}
                _ => failures.push(format!(
                    "{name}:{line_no}: compass gave {r:?}, expected a heading {expected:?}, for \
                     {show:?}"
                )),
            }
        }
    }
    fig.fixes = fixes.len();
    fig.headings = headings.len();

    // Every line in exactly one counter of each reader.
    let gs = gnss.stats();
    if gs.lines() != fig.lines as u64 {
        failures.push(format!("{name}: {} lines, GNSS counters {gs:?}", fig.lines));
    }
    let cs = compass_reader.stats();
    let compass_lines =
        cs.sentences + cs.checksum_errors + cs.bad_heading + cs.other_sentences + cs.malformed;
    if compass_lines != fig.lines as u64 || cs.sentences != fig.headings as u64 {
        failures.push(format!(
            "{name}: {} lines, {} headings, compass counters {cs:?}",
            fig.lines, fig.headings
        ));
    }
    // gpsd's decode.
    let chk = std::fs::read_to_string(path.with_extension("log.chk")).expect("read .chk");

    // The sentences gpsd took are echoed in its `.chk` (those its packet layer dropped, bad
    // checksums and the like, are not). Our refusals of sentences gpsd took are listed; of
    // those both refuse, counted; a sentence we read and gpsd dropped is a failure.
    let echoed: std::collections::HashSet<&str> = chk
        .lines()
        .filter(|l| !l.starts_with('{'))
        .map(str::trim_end)
        .collect();
    for (line_no, sentence, error) in &outcomes {
        let took = echoed.contains(sentence.as_str());
        match error {
            Some(e) if e.is_normal_traffic() => {}
            Some(e) if took => {
                let known = KNOWN.iter().position(|k| {
                    k.log == name
                        && k.side == Side::Refused
                        && matches!(k.at, At::Lines(a, b) if (a..=b).contains(line_no))
                });
                match known {
                    Some(k) => {
                        uses[k] += 1;
                        fig.listed += 1;
                        println!("  {name}:{line_no}: listed: our GNSS reader: {e}: {sentence:?}");
                    }
                    None => failures.push(format!(
                        "{name}:{line_no}: gpsd took {sentence:?}, our GNSS reader refuses it: {e}"
                    )),
                }
            }
            Some(_) => fig.refused_by_both += 1,
            None if !took => failures.push(format!(
                "{name}:{line_no}: our GNSS reader read {sentence:?}, which gpsd dropped"
            )),
            None => {}
        }
    }
    let mut tpvs: Vec<Tpv> = Vec::new();
    let mut gpsd_true: Vec<f64> = Vec::new();
    let mut gpsd_magnetic: Vec<f64> = Vec::new();
    for (i, line) in chk.lines().enumerate() {
        if !line.starts_with('{') {
            continue;
        }
        let chk_line = i + 1;
        fig.json_lines += 1;
        let v: Value = serde_json::from_str(line).expect("gpsd JSON");
        // gpsd's own output through our gpsd reader.
        let decoded = decode_gpsd(line);
        match &decoded {
            Err(e) if !e.is_normal_traffic() => failures.push(format!(
                "{name}.chk:{chk_line}: our gpsd reader: {e}: {line}"
            )),
            _ => {}
        }
        match v["class"].as_str() {
            Some("TPV") => {
                if let (Some(speed), Some(track)) = (v["speed"].as_f64(), v["track"].as_f64()) {
                    let time = v["time"].as_str().map(str::to_owned);
                    let time_s = decoded.as_ref().ok().and_then(|r| r.time_unix_s);
                    if time.is_some() && time_s.is_none() {
                        failures.push(format!(
                            "{name}.chk:{chk_line}: our gpsd reader gave no time for {line}"
                        ));
                    }
                    tpvs.push(Tpv {
                        chk_line,
                        time,
                        time_s,
                        speed,
                        track,
                        magtrack: v["magtrack"].as_f64(),
                    });
                }
            }
            Some("ATT") => {
                gpsd_true.extend(v["heading"].as_f64());
                gpsd_magnetic.extend(v["mheading"].as_f64());
            }
            _ => {}
        }
    }
    fig.tpvs = tpvs.len();

    // Speed and course, both ways.
    let offsets_s: &[f64] = TIME_OFFSETS
        .iter()
        .find(|(log, _, _)| *log == name)
        .map_or(&[0.0], |(_, offsets, _)| offsets);
    // Each offset other than 0 is needed: some fix matches with it and no other.
    for &offset in offsets_s.iter().filter(|&&o| o != 0.0) {
        let others: Vec<f64> = offsets_s.iter().copied().filter(|&o| o != offset).collect();
        let needing = fixes.iter().any(|f| {
            tpvs.iter().any(|t| alike(f, t, &[offset]))
                && !tpvs
                    .iter()
                    .any(|t| alike(f, t, &others) || alike(f, t, &[0.0]))
        });
        if !needing {
            failures.push(format!(
                "{name}: no fix needs the time offset {offset} s listed in TIME_OFFSETS"
            ));
        }
    }
    let unmatched_tpvs: Vec<&Tpv> = tpvs
        .iter()
        .filter(|t| !fixes.iter().any(|f| alike(f, t, offsets_s)))
        .collect();
    let unmatched_fixes: Vec<&Fix> = fixes
        .iter()
        .filter(|f| !tpvs.iter().any(|t| alike(f, t, offsets_s)))
        .collect();
    // The courses our reader decoded, and the HDG/HDM headings (for At::TrackFromHeading).
    let courses: Vec<f64> = fixes.iter().map(|f| f.track).collect();
    fig.tpvs_matched = tpvs.len() - unmatched_tpvs.len();
    fig.fixes_matched = fixes.len() - unmatched_fixes.len();

    // Each difference explained by a listed one, or a failure.
    let listed = |side: Side, explains: &dyn Fn(At) -> bool| -> Option<usize> {
        KNOWN
            .iter()
            .position(|k| k.log == name && k.side == side && explains(k.at))
    };
    for tpv in &unmatched_tpvs {
        let explains = |at: At| match at {
            At::Time(t) => tpv.time.as_deref() == Some(t),
            At::ChkLine(n) => tpv.chk_line == n,
            At::TrackFromHeading => track_from_heading(tpv, &magnetic, &courses),
            At::VtgKnots => fixes.iter().any(|f| knots_not_kmh(f, tpv, offsets_s)),
            At::Lines(..) | At::RmcVtgDisagree => false,
        };
        match listed(Side::Gpsd, &explains) {
            Some(k) => {
                uses[k] += 1;
                fig.listed += 1;
            }
            None => failures.push(format!("{name}: unlisted gpsd TPV: {tpv:?}")),
        }
    }
    for fix in &unmatched_fixes {
        let explains = |at: At| match at {
            At::Lines(first, last) => (first..=last).contains(&fix.line),
            At::TrackFromHeading => {
                let same: Vec<&Tpv> = tpvs
                    .iter()
                    .filter(|t| t.time_s.is_some() && same_time(fix, t, offsets_s))
                    .collect();
                same.iter()
                    .all(|t| track_from_heading(t, &magnetic, &courses))
            }
            At::VtgKnots => tpvs.iter().any(|t| knots_not_kmh(fix, t, offsets_s)),
            At::RmcVtgDisagree => fix.report.time_unix_s.is_some_and(|t| {
                fixes.iter().any(|vtg| {
                    in_cycle(vtg, t)
                        && ((vtg.speed - fix.speed).abs() > SPEED_TOL_MPS
                            || angle_between(vtg.track, fix.track) > TRACK_TOL_DEG)
                        && tpvs.iter().any(|g| {
                            same_time(fix, g, offsets_s)
                                && (alike(vtg, g, offsets_s) || knots_not_kmh(vtg, g, offsets_s))
                        })
                })
            }),
            At::Time(_) | At::ChkLine(_) => false,
        };
        match listed(Side::Ours, &explains) {
            Some(k) => {
                uses[k] += 1;
                fig.listed += 1;
            }
            None => failures.push(format!(
                "{name}: unlisted fix of ours: {fix:?} from {:?}",
                String::from_utf8_lossy(pieces[fix.line - 1].trim_ascii_end())
            )),
        }
    }
    // A listed range of our lines claims each fix in it.
    for k in KNOWN
        .iter()
        .filter(|k| k.log == name && k.side == Side::Ours)
    {
        if let At::Lines(first, last) = k.at {
            for fix in fixes.iter().filter(|f| (first..=last).contains(&f.line)) {
                if !unmatched_fixes.iter().any(|u| u.line == fix.line) {
                    failures.push(format!(
                        "{name}: line {} is in the listed lines {first}-{last} but matches \
                         gpsd's",
                        fix.line
                    ));
                }
            }
        }
    }

    // gpsd's ATT headings among ours: true (HDT, THS, PASHR) and magnetic (HDG, HDM).
    fig.gpsd_headings = gpsd_true.len() + gpsd_magnetic.len();
    for &h in &gpsd_true {
        if headings
            .iter()
            .any(|o| o.kind.is_true() && angle_between(o.true_deg, h) <= HEADING_TOL_DEG)
        {
            fig.gpsd_headings_matched += 1;
        } else {
            failures.push(format!("{name}: gpsd's ATT heading {h} is none of ours"));
        }
    }
    for &h in &gpsd_magnetic {
        if magnetic
            .iter()
            .any(|&o| angle_between(o, h) <= HEADING_TOL_DEG)
        {
            fig.gpsd_headings_matched += 1;
        } else {
            failures.push(format!("{name}: gpsd's ATT mheading {h} is none of ours"));
        }
    }
    fig
}

#[test]
fn gpsd_corpus_through_our_readers_agrees_with_gpsd() {
    let logs = logs();
    assert!(logs.len() >= 12, "only {} logs in the corpus", logs.len());
    let mut failures = Vec::new();
    let mut uses = vec![0; KNOWN.len()];
    let mut total = Figures::default();
    for path in &logs {
        let name = path.file_name().and_then(|n| n.to_str()).expect("log name");
        let f = run_log(path, &mut failures, &mut uses);
        println!("gpsd corpus {name}: {}", f.summary());
        total.add(&f);
    }
    println!(
        "gpsd corpus total: {} logs, {}",
        logs.len(),
        total.summary()
    );
    // The table stays honest: each listed difference still happens.
    for (k, n) in KNOWN.iter().zip(&uses) {
        println!("gpsd corpus listed: {} {:?} {:?}: {n}", k.log, k.side, k.at);
        if *n == 0 {
            failures.push(format!(
                "listed but no longer differs: {} {:?} {:?} ({})",
                k.log, k.side, k.at, k.reason
            ));
        }
    }
    for (log, _, _) in TIME_OFFSETS {
        if !logs.iter().any(|p| p.ends_with(log)) {
            failures.push(format!("TIME_OFFSETS names {log}, not in the corpus"));
        }
    }
    assert!(
        failures.is_empty(),
        "{} problems:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
