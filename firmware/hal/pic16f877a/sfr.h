/* PIC16F877A special function registers used by this firmware (DS39582B).
 * Debian's SDCC source has no pic14 device headers, so we declare our own;
 * INDF, PCL, STATUS, FSR and PCLATH are also what libsdcc links against. */
#ifndef ALM_PIC16F877A_SFR_H
#define ALM_PIC16F877A_SFR_H

extern __sfr __at(0x0000) INDF;
extern __sfr __at(0x0002) PCL;
extern __sfr __at(0x0003) STATUS;
extern __sfr __at(0x0004) FSR;
extern __sfr __at(0x0005) PORTA;
extern __sfr __at(0x0006) PORTB;
extern __sfr __at(0x0007) PORTC;
extern __sfr __at(0x0008) PORTD;
extern __sfr __at(0x0009) PORTE;
extern __sfr __at(0x000A) PCLATH;
extern __sfr __at(0x000B) INTCON;
extern __sfr __at(0x000C) PIR1;
extern __sfr __at(0x0010) T1CON;
extern __sfr __at(0x0012) T2CON;
extern __sfr __at(0x0015) CCPR1L;
extern __sfr __at(0x0016) CCPR1H;
extern __sfr __at(0x0017) CCP1CON;
extern __sfr __at(0x0018) RCSTA;
extern __sfr __at(0x0019) TXREG;
extern __sfr __at(0x001A) RCREG;
extern __sfr __at(0x001B) CCPR2L;
extern __sfr __at(0x001D) CCP2CON;
extern __sfr __at(0x001E) ADRESH;
extern __sfr __at(0x001F) ADCON0;
extern __sfr __at(0x0081) OPTION_REG;
extern __sfr __at(0x0085) TRISA;
extern __sfr __at(0x0086) TRISB;
extern __sfr __at(0x0087) TRISC;
extern __sfr __at(0x0088) TRISD;
extern __sfr __at(0x0089) TRISE;
extern __sfr __at(0x008C) PIE1;
extern __sfr __at(0x0092) PR2;
extern __sfr __at(0x0098) TXSTA;
extern __sfr __at(0x0099) SPBRG;
extern __sfr __at(0x009C) CMCON;
extern __sfr __at(0x009E) ADRESL;
extern __sfr __at(0x009F) ADCON1;
extern __sfr __at(0x010C) EEDATA;
extern __sfr __at(0x010D) EEADR;
extern __sfr __at(0x018C) EECON1;
extern __sfr __at(0x018D) EECON2;

/* bit masks */
#define STATUS_TO 0x10
#define ADCON0_GO 0x04
#define INTCON_GIE 0x80
#define INTCON_PEIE 0x40
#define PIE1_CCP1IE 0x04
#define PIR1_RCIF 0x20
#define PIR1_TXIF 0x10
#define PIR1_CCP1IF 0x04
#define RCSTA_SPEN 0x80
#define RCSTA_CREN 0x10
#define RCSTA_FERR 0x04
#define RCSTA_OERR 0x02
#define TXSTA_TXEN 0x20
#define TXSTA_BRGH 0x04
#define TXSTA_TRMT 0x02
#define EECON1_EEPGD 0x80
#define EECON1_WREN 0x04
#define EECON1_WR 0x02
#define EECON1_RD 0x01

#endif
