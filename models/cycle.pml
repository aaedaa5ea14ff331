/*
 * cycle.pml: a Promela model of swarm's command protocol (docs/protocol.md).
 * What is checked, with which bounds and how to run it: docs/verification.md.
 *
 * Theory of operation
 * -------------------
 * NBOTS bots (2 or 3), addresses 0 .. NBOTS-1; a lower address has priority. Each bot runs an
 * initiator machine (I_IDLE, I_SENDING = swarm.protocol.cycle.InitiatorState) and a responder
 * machine (R_IDLE, R_ACKING = ResponderState). One process per bot handles both, one input at a
 * time, as swarm.protocol.endpoint.Endpoint does: every input (a message, a timer, a start, a
 * restart) is one d_step, and every table row of docs/protocol.md is one branch, marked by
 * T_I / T_R with its trigger (mtype:trigger).
 *
 * Each bot has a fixed script of NCMDb (at most MAXC = 2) commands, all submitted at boot, in
 * order: its queue. Seqs are allocated at submission, so the k-th command of an incarnation has
 * seq k+1 (as swarm.protocol.endpoint does).
 *   NBOTS == 2  crossing: bot 0 sends NCMD0 (default 2) commands to bot 1 (SET_PREDECESSOR, then
 *               ASCEND_START) while bot 1 sends NCMD1 (default 1) to bot 0 (ARRIVAL, DESCEND_START).
 *   NBOTS == 3  circular: bot b sends NCMDb (default 1) commands to bot b+1 mod 3 (first
 *               TRANSMIT_START, TRANSMIT_STOP, DESCEND_START from bots 0, 1, 2; then ARRIVAL).
 *
 * Two networks:
 *   -DSTICKY_NET  (the safety runs) every message ever sent stays deliverable forever, any number
 *                 of times, in any order: unbounded duplication, reordering and delay, and loss
 *                 (a message need never be delivered). The set of sent messages is one bit mask,
 *                 so this is both the most hostile network and the smallest state.
 *   default (bag) a multiset of in-flight messages, kept sorted so that equal bags are equal
 *                 states. Any message in it may be delivered next (reordering), and a network
 *                 process may drop one (at most MAX_LOSS in a run) or copy one (at most MAX_DUP).
 *                 Every run ends, so the liveness runs use it.
 *
 * Timers: the retry timer is armed exactly while the initiator is I_SENDING, the ACK timer exactly
 * while the responder is R_ACKING.
 *   -DEAGER_TIMERS  an armed timer may fire at any moment, even with its answer in flight: every
 *                   possible timing (the safety runs).
 *   default (fair)  the usual spin abstraction of a timer longer than a round trip: a timer fires
 *                   only when the network is quiet (nothing in flight, no queued command able to
 *                   start). And, the retry and ACK intervals being equal (0.1 s), armed timers
 *                   fire in rounds: no timer fires twice before every other armed timer fired
 *                   once (a re-armed timer starts a fresh round). Without that, a timer could burn
 *                   a whole retry budget while its peer's cycle is still running, which no real
 *                   clock allows. The liveness runs use it.
 *
 * Macros: NBOTS (2|3), NCMD0, NCMD1, NCMD2, MAX_ATTEMPTS (transmissions per command, counted
 * across yields), MAX_ACKS (ACKs per responder cycle), MAX_LOSS, MAX_DUP, CAP (the bag's size;
 * sending into a full bag fails an assertion, so CAP never hides a behaviour), STICKY_NET,
 * EAGER_TIMERS, and
 *   RESTART         bot 0 may restart once, at any moment: a new epoch, both machines and all
 *                   memory reset, and its new incarnation submits its script again (the old
 *                   incarnation's unfinished commands are aborted; its messages stay in flight)
 *   COVERAGE        print each (machine, trigger, source, dest) the search takes (C code: gcc)
 * and mutants, each of which must make a check fail (the model's teeth):
 *   NO_YIELD        a SENDING initiator never yields (the paper's "ignore while busy")
 *   ACCEPT_ANY_ACK  the initiator accepts any ACK from its peer, whatever its epoch and seq
 *   ACCEPT_ANY_STOP_ACK  the responder accepts any STOP_ACK from its peer
 *   SEQ_AT_START    a seq is allocated each time a cycle starts, not at submission
 *   NO_EPOCH        the responder classifies a command by its seq alone
 *
 * Properties
 *   Safety, asserted in every run over ghost variables that record what was submitted, delivered
 *   and completed: guarantees 1 (atomicity), 2 (ordering), 3 (at most once per responder
 *   incarnation; Completed implies delivered) and 4 (ACK and STOP_ACK act only for the matching
 *   cycle) of docs/protocol.md, and that a state where nothing can move has ended every command.
 *   Liveness, ltl, checked with pan -a -f -N <name>: "ended", every command of the current
 *   incarnations ends Completed or Failed; "completed", every one ends Completed (guarantees 5
 *   and 6: no deadlock, and nothing fails while the retry budget covers what loss, duplicates
 *   and yields can use up; docs/verification.md gives the budgets that pass and fail).
 */

/* ---------------------------------------------------------------- configuration */

#ifndef NBOTS
#define NBOTS 2
#endif
#ifndef MAX_ATTEMPTS
#define MAX_ATTEMPTS 3
#endif
#ifndef MAX_ACKS
#define MAX_ACKS 2
#endif
#ifndef MAX_LOSS
#define MAX_LOSS 1
#endif
#ifndef MAX_DUP
#define MAX_DUP 0
#endif
#ifndef CAP
#define CAP 8
#endif
#ifndef NCMD0
#if NBOTS == 2
#define NCMD0 2
#else
#define NCMD0 1
#endif
#endif
#ifndef NCMD1
#define NCMD1 1
#endif
#ifndef NCMD2
#define NCMD2 1
#endif

#define MAXC 2              /* most commands in one bot's script */
#ifdef RESTART
#define NEPOCH 2
#else
#define NEPOCH 1
#endif
#ifdef SEQ_AT_START
#define NSQ 4               /* seqs one incarnation can use */
#else
#define NSQ MAXC
#endif

#if defined(STICKY_NET) && !defined(EAGER_TIMERS)
#error "STICKY_NET is never quiet: use it with EAGER_TIMERS"
#endif

#if NCMD0 > MAXC || NCMD1 > MAXC || NCMD2 > MAXC
#error "a script has at most MAXC commands"
#endif

/* the scripts: how many commands bot b sends, and its k-th command's destination and kind
 * (spin cannot parse a conditional nested in the then-branch of another) */
#if NBOTS == 2
#define NCMD(b)     ((b) == 0 -> NCMD0 : NCMD1)
#define CDST(b, k)  (1 - (b))
#define CKIND(b, k) ((b) == 0 && (k) == 0 -> SET_PREDECESSOR : ((b) == 0 -> ASCEND_START : \
                    ((k) == 0 -> ARRIVAL : DESCEND_START)))
#elif NBOTS == 3
#define NCMD(b)     ((b) == 0 -> NCMD0 : ((b) == 1 -> NCMD1 : NCMD2))
#define CDST(b, k)  (((b) + 1) % 3)
#define CKIND(b, k) ((b) == 0 && (k) == 0 -> TRANSMIT_START : ((b) == 1 && (k) == 0 -> \
                    TRANSMIT_STOP : ((b) == 2 && (k) == 0 -> DESCEND_START : ARRIVAL)))
#else
#error "NBOTS must be 2 or 3"
#endif

/* ---------------------------------------------------------------- names shared with Python */

/* swarm.protocol.message.Kind: the six command kinds, ACK and STOP_ACK (BEACON runs no cycle) */
mtype:kind = { ASCEND_START, DESCEND_START, TRANSMIT_START, TRANSMIT_STOP, SET_PREDECESSOR,
               ARRIVAL, ACK, STOP_ACK };
/* swarm.protocol.cycle.InitiatorState */
mtype:istate = { I_IDLE, I_SENDING };
/* swarm.protocol.cycle.ResponderState */
mtype:rstate = { R_IDLE, R_ACKING };
/* the triggers of INITIATOR_TRANSITIONS and RESPONDER_TRANSITIONS (printed in simulations) */
mtype:trigger = { start, retry_timeout, ack, stale_ack, yield_to, command_new, command_duplicate,
                  command_stale, command_busy, command_same, ack_timeout, stop_ack,
                  stale_stop_ack };

/* ---------------------------------------------------------------- protocol state */

#define PEER(b, p) ((b) * NBOTS + (p))

mtype:istate ist[NBOTS] = I_IDLE;
mtype:rstate rst[NBOTS] = R_IDLE;
byte epoch[NBOTS];          /* the bot's own epoch */
byte qi[NBOTS];             /* script index of the command at the head of the queue */
byte att[NBOTS];            /* transmissions of the head command, kept across a yield */
byte lc[NBOTS * NBOTS];     /* initiator: seq of the last cycle completed with each peer (0 none) */
byte mem_e[NBOTS * NBOTS];  /* responder: newest (epoch, seq) delivered per peer (mem_q 0 none) */
byte mem_q[NBOTS * NBOTS];
byte rpeer[NBOTS];          /* responder: the cycle being ACKed (peer, epoch, seq), ACKs sent */
byte rep[NBOTS];
byte rq[NBOTS];
byte acks[NBOTS];
#ifdef SEQ_AT_START
byte nseq[NBOTS];           /* mutant: the seq counter, advanced at each start */
byte cseq[NBOTS];
#define SEQ(b) cseq[b]
#else
#define SEQ(b) (qi[b] + 1)  /* allocated at submission */
#endif
#ifndef EAGER_TIMERS
bit rt_f[NBOTS];            /* fair timers: this round, the retry / ACK timer already fired */
bit at_f[NBOTS];
#define DISARM(flag) flag = 0
#else
#define DISARM(flag) skip
#endif
#ifdef RESTART
bool restarted;
#endif

/* ---------------------------------------------------------------- ghosts (specification only) */

/* A command is named by (initiator s, its epoch e, its script index k). */
#define BIT(s, e, k) (1 << ((((s) * NEPOCH) + (e)) * MAXC + (k)))
#ifdef SEQ_AT_START
byte g_k[NBOTS * NEPOCH * (NSQ + 1)];   /* which script index each seq was given to */
#define KOF(s, e, q) g_k[((s) * NEPOCH + (e)) * (NSQ + 1) + (q)]
#else
#define KOF(s, e, q) ((q) - 1)
#endif
#define ORDER(e, k) ((e) * MAXC + (k) + 1)  /* submission order within one initiator's life */

int g_deliv[NBOTS];             /* delivered to the current incarnation of each responder */
int g_ever;                     /* delivered to some incarnation */
int g_done;                     /* Completed */
byte g_last[NBOTS * NBOTS];     /* [r, s]: ORDER of the last command of s delivered to r (0 none) */
byte g_out[NBOTS * MAXC];       /* outcome of each command of the current incarnations */
#define COMPLETED 1
#define FAILED 2

/* Guarantee 1, atomicity, asserted after every step. */
#define ONE_CYCLE(b) (ist[b] == I_IDLE || rst[b] == R_IDLE)
#if NBOTS == 2
#define ATOMICITY (ONE_CYCLE(0) && ONE_CYCLE(1))
#else
#define ATOMICITY (ONE_CYCLE(0) && ONE_CYCLE(1) && ONE_CYCLE(2))
#endif

/* ---------------------------------------------------------------- the network */

#ifdef STICKY_NET

/* Message n, a bit of `sent`, is (class, initiator of its cycle, epoch, seq); class 0 is the
 * command, 1 its ACK, 2 its STOP_ACK. The script fixes the rest. */
int sent;
#define NBITS         (3 * NBOTS * NEPOCH * NSQ)
#define MID(c, i, e, q) ((((c) * NBOTS + (i)) * NEPOCH + (e)) * NSQ + (q) - 1)
#define S_C(n)        ((n) / (NBOTS * NEPOCH * NSQ))
#define S_I(n)        (((n) / (NEPOCH * NSQ)) % NBOTS)
#define S_E(n)        (((n) / NSQ) % NEPOCH)
#define S_Q(n)        ((n) % NSQ + 1)
#define S_PEER(n)     CDST(S_I(n), KOF(S_I(n), S_E(n), S_Q(n)))
#define S_DST(n)      (S_C(n) == 1 -> S_I(n) : S_PEER(n))

inline send(sk, ss, sd, se, sq) {
  if
  :: sk == ACK -> o = MID(1, sd, se, sq)
  :: sk == STOP_ACK -> o = MID(2, ss, se, sq)
  :: else -> o = MID(0, ss, se, sq)
  fi;
  assert(sq >= 1 && sq <= NSQ && o < NBITS);
  /* the bit names the message: its source and destination follow from the script */
  assert(S_DST(o) == sd && (S_C(o) == 1 -> S_PEER(o) : S_I(o)) == ss);
  sent = sent | (1 << o);
  o = 0
}

/* deliver (a copy of) message n */
#define RX(n) :: d_step { ((sent >> (n)) & 1) && S_DST(n) == me -> \
  ms = S_I(n); mep = S_E(n); mq = S_Q(n); k = KOF(ms, mep, mq); \
  if :: S_C(n) == 0 -> mk = CKIND(ms, k) :: S_C(n) == 1 -> mk = ACK; ms = S_PEER(n) \
     :: else -> mk = STOP_ACK fi; k = 0; \
  receive() }

#else /* the bag */

short bag[CAP];             /* bag[0 .. nf-1], sorted */
byte nf;
byte lost;
byte dups;

#define ENC(k, s, d, e, q) (((((k) * 4 + (s)) * 4 + (d)) * 4 + (e)) * 16 + (q))
#define M_KIND(c)          ((c) / 1024)
#define M_SRC(c)           (((c) / 256) % 4)
#define M_DST(c)           (((c) / 64) % 4)
#define M_EP(c)            (((c) / 16) % 4)
#define M_SEQ(c)           ((c) % 16)

/* insert the message held in v, keeping the bag sorted */
inline put(v) {
  assert(nf < CAP);
  j = nf;
  do
  :: j > 0 && bag[j - 1] > v -> bag[j] = bag[j - 1]; j--
  :: else -> break
  od;
  bag[j] = v;
  nf++;
  j = 0
}

/* remove bag[n] into m */
inline take(n) {
  m = bag[n];
  j = n;
  do
  :: j + 1 < nf -> bag[j] = bag[j + 1]; j++
  :: else -> break
  od;
  nf--;
  bag[nf] = 0;
  j = 0
}

inline send(sk, ss, sd, se, sq) {
  o = ENC(sk, ss, sd, se, sq);
  put(o);
  o = 0
}

/* bag[n] exists and is the first copy of its value (equal messages are adjacent) */
#define FIRST(n) (nf > (n) && ((n) == 0 || bag[n] != bag[(n) - ((n) > 0)]))

/* deliver message bag[n] */
#define RX(n) :: d_step { FIRST(n) && M_DST(bag[n]) == me -> take(n); \
  mk = M_KIND(m); ms = M_SRC(m); mep = M_EP(m); mq = M_SEQ(m); assert(M_DST(m) == me); m = 0; \
  receive() }

#endif

/* ---------------------------------------------------------------- timers */

#define CAN_START(b) (ist[b] == I_IDLE && rst[b] == R_IDLE && qi[b] < NCMD(b))

#ifdef EAGER_TIMERS
#define MAY_FIRE(flag) true
#define FIRED(flag)    skip
#else
#define UNFIRED(b)   ((ist[b] == I_SENDING && !rt_f[b]) || (rst[b] == R_ACKING && !at_f[b]))
#if NBOTS == 2
#define QUIET     (nf == 0 && !CAN_START(0) && !CAN_START(1))
#define ALL_FIRED (!UNFIRED(0) && !UNFIRED(1))
#else
#define QUIET     (nf == 0 && !CAN_START(0) && !CAN_START(1) && !CAN_START(2))
#define ALL_FIRED (!UNFIRED(0) && !UNFIRED(1) && !UNFIRED(2))
#endif
#define MAY_FIRE(flag) (QUIET && (!flag || ALL_FIRED))
/* a new round begins when every armed timer has fired */
#define FIRED(flag) \
  if \
  :: ALL_FIRED -> j = 0; do :: j < NBOTS -> rt_f[j] = 0; at_f[j] = 0; j++ :: else -> break od; j = 0 \
  :: else -> skip \
  fi; \
  flag = 1
#endif

/* ---------------------------------------------------------------- coverage */

#ifdef COVERAGE
c_code {
  static int seen_[64];
  static void cover_(int id, const char *what)
  {
    if (!seen_[id]) { seen_[id] = 1; printf("COVER %s\n", what); fflush(stdout); }
  }
}
/* initiator trigger t, number n: print "initiator t <state before> <state after>" once */
#define C_I(t, n) ci = (wi == I_SENDING) * 2 + (ist[me] == I_SENDING); \
  c_code { cover_(4 * n + Pbot->ci, Pbot->ci == 0 ? "initiator " #t " I_IDLE I_IDLE" : \
    Pbot->ci == 1 ? "initiator " #t " I_IDLE I_SENDING" : Pbot->ci == 2 ? \
    "initiator " #t " I_SENDING I_IDLE" : "initiator " #t " I_SENDING I_SENDING"); }; ci = 0
#define C_R(t, n) ci = (wr == R_ACKING) * 2 + (rst[me] == R_ACKING); \
  c_code { cover_(32 + 4 * n + Pbot->ci, Pbot->ci == 0 ? "responder " #t " R_IDLE R_IDLE" : \
    Pbot->ci == 1 ? "responder " #t " R_IDLE R_ACKING" : Pbot->ci == 2 ? \
    "responder " #t " R_ACKING R_IDLE" : "responder " #t " R_ACKING R_ACKING"); }; ci = 0
#else
#define C_I(t, n) skip
#define C_R(t, n) skip
#endif
/* a trace line per table row taken (printed by spin simulations and trail replays only) */
#define T_I(t, n) tr = t; printf("bot %d initiator %e: %e -> %e\n", me, tr, wi, ist[me]); tr = 0; \
  C_I(t, n)
#define T_R(t, n) tr = t; printf("bot %d responder %e: %e -> %e\n", me, tr, wr, rst[me]); tr = 0; \
  C_R(t, n)

/* ---------------------------------------------------------------- the bot */

#define me _pid

/* the head command leaves the queue, Completed or Failed */
inline finish(outcome) {
  g_out[me * MAXC + qi[me]] = outcome;
  if
  :: outcome == COMPLETED -> printf("bot %d: Completed command %d\n", me, qi[me])
  :: else -> printf("bot %d: Failed command %d\n", me, qi[me])
  fi;
  ist[me] = I_IDLE;
  DISARM(rt_f[me]);
  att[me] = 0;
  qi[me]++
}

inline acking_done() {
  rst[me] = R_IDLE;
  DISARM(at_f[me]);
  rpeer[me] = 0; rep[me] = 0; rq[me] = 0; acks[me] = 0
}

/* an ACK (ms, mep, mq) arrived */
inline on_ack() {
  if
#ifdef ACCEPT_ANY_ACK
  :: ist[me] == I_SENDING && ms == CDST(me, qi[me]) ->
#else
  :: ist[me] == I_SENDING && ms == CDST(me, qi[me]) && mep == epoch[me] && mq == SEQ(me) ->
#endif
     /* ack: Completed, send STOP_ACK, remember the cycle */
     assert(g_ever & BIT(me, epoch[me], qi[me]));           /* guarantee 3: Completed => delivered */
     assert(mep == epoch[me] && mq == SEQ(me));             /* guarantee 4: the matching ACK */
     g_done = g_done | BIT(me, epoch[me], qi[me]);
     lc[PEER(me, ms)] = SEQ(me);
     send(STOP_ACK, me, ms, epoch[me], SEQ(me));
     finish(COMPLETED);
     T_I(ack, 0)
  :: else ->
     /* stale_ack: a late ACK of the last cycle completed with that peer gets its STOP_ACK again */
     if
     :: mep == epoch[me] && mq != 0 && lc[PEER(me, ms)] == mq -> send(STOP_ACK, me, ms, mep, mq)
     :: else -> skip
     fi;
     T_I(stale_ack, 1)
  fi
}

/* a STOP_ACK (ms, mep, mq) arrived */
inline on_stop_ack() {
  if
#ifdef ACCEPT_ANY_STOP_ACK
  :: rst[me] == R_ACKING && ms == rpeer[me] ->
#else
  :: rst[me] == R_ACKING && ms == rpeer[me] && mep == rep[me] && mq == rq[me] ->
#endif
     /* guarantee 4: the cycle it ends is one its initiator has completed */
     assert(g_done & BIT(rpeer[me], rep[me], KOF(rpeer[me], rep[me], rq[me])));
     acking_done();
     T_R(stop_ack, 0)
  :: else ->
     T_R(stale_stop_ack, 1)
  fi
}

/* the responder takes the command (mk, ms, mep, mq): deliver it (is_new) or re-ACK it */
inline accept(is_new) {
  if
  :: is_new ->
     k = KOF(ms, mep, mq);
     assert(CDST(ms, k) == me && CKIND(ms, k) == mk);       /* what was submitted, to whom */
     assert(!(g_deliv[me] & BIT(ms, mep, k)));              /* guarantee 3: at most once */
     assert(ORDER(mep, k) > g_last[PEER(me, ms)]);          /* guarantee 2: in submission order */
     g_deliv[me] = g_deliv[me] | BIT(ms, mep, k);
     g_ever = g_ever | BIT(ms, mep, k);
     g_last[PEER(me, ms)] = ORDER(mep, k);
     printf("bot %d: Delivered %e from %d\n", me, mk, ms);
     k = 0;
     mem_e[PEER(me, ms)] = mep;
     mem_q[PEER(me, ms)] = mq;
     rst[me] = R_ACKING;
     T_R(command_new, 2)
  :: else ->
     rst[me] = R_ACKING;
     T_R(command_duplicate, 3)
  fi;
  rpeer[me] = ms; rep[me] = mep; rq[me] = mq; acks[me] = 1;
  send(ACK, me, ms, mep, mq)
}

/* a command (mk, ms, mep, mq) arrived */
inline on_command() {
  if
  :: rst[me] == R_ACKING ->
     if
     :: ms == rpeer[me] && mep == rep[me] && mq == rq[me] ->
        /* command_same; as swarm/protocol/cycle.py does, this ACK counts and re-arms the timer */
        if :: acks[me] < MAX_ACKS -> acks[me]++ :: else -> skip fi;
        DISARM(at_f[me]);
        send(ACK, me, ms, mep, mq);
        T_R(command_same, 4)
     :: else ->
        T_R(command_busy, 5)
     fi
  :: else ->
     /* classify against the newest (epoch, seq) delivered from ms: 1 new, 2 duplicate, 0 stale */
#ifdef NO_EPOCH
     mep_ = mep; mep = mem_e[PEER(me, ms)];  /* mutant: the epoch is not compared */
#endif
     if
     :: mem_q[PEER(me, ms)] == 0 || mep > mem_e[PEER(me, ms)] ||
        (mep == mem_e[PEER(me, ms)] && mq > mem_q[PEER(me, ms)]) -> cls = 1
     :: mep == mem_e[PEER(me, ms)] && mq == mem_q[PEER(me, ms)] -> cls = 2
     :: else -> cls = 0
     fi;
#ifdef NO_EPOCH
     mep = mep_; mep_ = 0;
#endif
     if
     :: cls == 0 ->
        T_R(command_stale, 6)
#ifndef NO_YIELD
     :: cls != 0 && ist[me] == I_SENDING && ms < me ->
        /* yield_to: the command stays at the head of the queue, its attempts kept */
        ist[me] = I_IDLE;
        DISARM(rt_f[me]);
        T_I(yield_to, 2);
        accept(cls == 1)
#endif
     :: else ->
        if
        :: ist[me] == I_SENDING -> T_R(command_busy, 5)
        :: else -> accept(cls == 1)
        fi
     fi;
     cls = 0
  fi
}

/* the message (mk, ms, mep, mq), addressed to me, is delivered */
inline receive() {
  printf("bot %d <- %e from %d (epoch %d, seq %d)\n", me, mk, ms, mep, mq);
  wi = ist[me]; wr = rst[me];
  if
  :: mk == ACK -> on_ack()
  :: mk == STOP_ACK -> on_stop_ack()
  :: else -> on_command()
  fi;
  assert(ATOMICITY);
  mk = 0; ms = 0; mep = 0; mq = 0; wi = 0; wr = 0
}

active [NBOTS] proctype bot() {
  short m, o;
  mtype:kind mk;
  byte ms, mep, mq, j, k, cls, ci;
#ifdef NO_EPOCH
  byte mep_;
#endif
  mtype:istate wi;
  mtype:rstate wr;
  mtype:trigger tr;

  assert(_pid < NBOTS);
end:
  do
  :: d_step { CAN_START(me) ->
       /* start: send the head command; every transmission counts, also the first after a
        * yield, so a command whose budget a yield has used up fails without being sent */
       wi = ist[me];
       if
       :: att[me] < MAX_ATTEMPTS ->
          ist[me] = I_SENDING;
          att[me]++;
#ifdef SEQ_AT_START
          nseq[me]++; cseq[me] = nseq[me]; assert(nseq[me] <= NSQ);
          KOF(me, epoch[me], cseq[me]) = qi[me];
#endif
          send(CKIND(me, qi[me]), me, CDST(me, qi[me]), epoch[me], SEQ(me))
       :: else -> finish(FAILED)
       fi;
       T_I(start, 3);
       assert(ATOMICITY);
       wi = 0 }
  :: d_step { ist[me] == I_SENDING && MAY_FIRE(rt_f[me]) ->
       /* retry_timeout: resend, or Failed */
       wi = ist[me];
       FIRED(rt_f[me]);
       if
       :: att[me] < MAX_ATTEMPTS ->
          att[me]++;
          send(CKIND(me, qi[me]), me, CDST(me, qi[me]), epoch[me], SEQ(me))
       :: else -> finish(FAILED)
       fi;
       T_I(retry_timeout, 4);
       assert(ATOMICITY);
       wi = 0 }
  :: d_step { rst[me] == R_ACKING && MAY_FIRE(at_f[me]) ->
       /* ack_timeout: ACK again, or give up waiting for STOP_ACK */
       wr = rst[me];
       FIRED(at_f[me]);
       if
       :: acks[me] < MAX_ACKS ->
          acks[me]++;
          send(ACK, me, rpeer[me], rep[me], rq[me])
       :: else -> acking_done()
       fi;
       T_R(ack_timeout, 7);
       assert(ATOMICITY);
       wr = 0 }
#ifdef RESTART
  :: d_step { me == 0 && !restarted ->
       /* the bot restarts: a new epoch, everything else forgotten */
       restarted = 1;
       epoch[me]++;
       ist[me] = I_IDLE; rst[me] = R_IDLE; DISARM(rt_f[me]); DISARM(at_f[me]);
       att[me] = 0; qi[me] = 0;
       rpeer[me] = 0; rep[me] = 0; rq[me] = 0; acks[me] = 0;
#ifdef SEQ_AT_START
       nseq[me] = 0; cseq[me] = 0;
#endif
       j = 0;
       do
       :: j < NBOTS ->
          lc[PEER(me, j)] = 0; mem_e[PEER(me, j)] = 0; mem_q[PEER(me, j)] = 0;
          g_last[PEER(me, j)] = 0;
          j++
       :: else -> break
       od;
       j = 0;
       do
       :: j < MAXC -> g_out[me * MAXC + j] = 0; j++
       :: else -> break
       od;
       j = 0;
       g_deliv[me] = 0 }
#endif
#ifdef STICKY_NET
  RX(0) RX(1) RX(2) RX(3) RX(4) RX(5) RX(6) RX(7) RX(8) RX(9) RX(10) RX(11)
#if NBITS > 12
  RX(12) RX(13) RX(14) RX(15) RX(16) RX(17)
#endif
#if NBITS > 18
  RX(18) RX(19) RX(20) RX(21) RX(22) RX(23)
#endif
#if NBITS > 24
#error "at most 24 message bits"
#endif
#else
  RX(0) RX(1) RX(2) RX(3) RX(4) RX(5) RX(6) RX(7)
#if CAP > 8
  RX(8) RX(9) RX(10) RX(11)
#endif
#if CAP > 12
  RX(12) RX(13) RX(14) RX(15)
#endif
#if CAP > 16
#error "CAP is at most 16"
#endif
#endif
  od
}

#ifndef STICKY_NET
/* the bag network loses and duplicates, within its budgets */
#define LOSE(n) :: d_step { FIRST(n) && lost < MAX_LOSS -> take(n); lost++; \
  printf("network: lost %d -> %d (epoch %d, seq %d)\n", M_SRC(m), M_DST(m), M_EP(m), M_SEQ(m)); m = 0 }
#define DUP(n)  :: d_step { FIRST(n) && dups < MAX_DUP && nf < CAP -> m = bag[n]; put(m); dups++; \
  printf("network: copied %d -> %d (epoch %d, seq %d)\n", M_SRC(m), M_DST(m), M_EP(m), M_SEQ(m)); m = 0 }

active proctype network() {
  short m;
  byte j;
end:
  do
  LOSE(0) LOSE(1) LOSE(2) LOSE(3) LOSE(4) LOSE(5) LOSE(6) LOSE(7)
  DUP(0) DUP(1) DUP(2) DUP(3) DUP(4) DUP(5) DUP(6) DUP(7)
#if CAP > 8
  LOSE(8) LOSE(9) LOSE(10) LOSE(11) DUP(8) DUP(9) DUP(10) DUP(11)
#endif
#if CAP > 12
  LOSE(12) LOSE(13) LOSE(14) LOSE(15) DUP(12) DUP(13) DUP(14) DUP(15)
#endif
  od
}
#endif

/* ---------------------------------------------------------------- properties */

/* (no conditional expressions below: in ltl, "->" is implication) */
#define NOFAIL(b, k) (g_out[(b) * MAXC + (k)] != FAILED)
#define NOFAILS(b)   (NOFAIL(b, 0) && NOFAIL(b, 1))
#if NBOTS == 2
#define ALL_ENDED     (qi[0] == NCMD0 && qi[1] == NCMD1)
#define ALL_COMPLETED (ALL_ENDED && NOFAILS(0) && NOFAILS(1))
#else
#define ALL_ENDED     (qi[0] == NCMD0 && qi[1] == NCMD1 && qi[2] == NCMD2)
#define ALL_COMPLETED (ALL_ENDED && NOFAILS(0) && NOFAILS(1) && NOFAILS(2))
#endif

/* A state where nothing else can move has ended every command (with STICKY_NET no state is
 * final). Looping there also makes the final state a cycle that pan -a -f sees: weak fairness
 * alone ignores the stutter at a final state, which would make the ltl checks vacuous. */
active proctype watchdog() {
end:
  do
  :: timeout -> assert(ALL_ENDED)
  od
}

/* guarantees 5 and 6 (run with pan -a -f -N ended, or -N completed) */
ltl ended { <>[] ALL_ENDED }
ltl completed { <>[] ALL_COMPLETED }
