// Reads NMEA 0183 sentences on stdin, one per line, and parses each with Signal K's own
// parser (@signalk/nmea0183-signalk). Prints one JSON object per sentence: the line and the
// Signal K delta it gives (null when the parser gives none, e.g. ROT with status V), or the
// error. Used by tests/outputs.rs.
let Parser
try {
  Parser = require('@signalk/nmea0183-signalk')
} catch (e) {
  console.error(`@signalk/nmea0183-signalk is not installed: npm ci --prefix tests/clients (.ci/run does it): ${e.message}`)
  process.exit(2)
}
const parser = new Parser()
const lines = require('fs').readFileSync(0, 'utf8').split('\n')
for (const line of lines) {
  if (line.trim() === '') continue
  try {
    console.log(JSON.stringify({ line, delta: parser.parse(line) }))
  } catch (e) {
    console.log(JSON.stringify({ line, error: e.message }))
  }
}
